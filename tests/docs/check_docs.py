#!/usr/bin/env python3
"""Checks that README.md and docs/*.md say what is true now.

- Every relative link names a file that exists, and its #anchor a heading of that file
  (GitHub's heading ids).
- Every fenced block right after `<!-- spec: PATH -->` is the file PATH, byte for byte.
- Every fenced block right after `<!-- demo-output -->` is the fit table that
  `grainsweep run examples/quick.json` prints: run in a temporary directory, or read from
  --output FILE (a saved standard output of that command).

usage: check_docs.py --root SOURCE_DIR (--grainsweep BIN | --output FILE | --links-only)
"""
import argparse
import pathlib
import re
import subprocess
import sys
import tempfile

FENCE = re.compile(r"^(```+|~~~+)")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
MARK = re.compile(r"^<!-- (spec: (\S+)|demo-output) -->$")


def split_code(lines):
    """(prose lines with their numbers, fenced blocks as (start line, marker line, text))."""
    prose, blocks = [], []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            prose.append((i + 1, lines[i]))
            i += 1
            continue
        start, body = i, []
        i += 1
        while i < len(lines) and not lines[i].startswith(m.group(1)):
            body.append(lines[i])
            i += 1
        marker = lines[start - 1] if start > 0 else ""
        blocks.append((start + 1, marker, "".join(l + "\n" for l in body)))
        i += 1
    return prose, blocks


def slug(heading):
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path):
    prose, _ = split_code(path.read_text(encoding="utf-8").split("\n"))
    seen, out = {}, set()
    for _, line in prose:
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        s = slug(m.group(1))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def check_links(doc, prose, problems):
    for number, line in prose:
        line = re.sub(r"`[^`]*`", "", line)  # a link inside inline code is text
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):
                continue  # http:, https:, mailto:
            file_part, _, anchor = target.partition("#")
            dest = (doc.parent / file_part).resolve() if file_part else doc
            where = f"{doc}:{number}: link {target}"
            if not dest.exists():
                problems.append(f"{where}: {dest} does not exist")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                problems.append(f"{where}: {dest.name} has no heading #{anchor}")


def fit_table(stdout):
    lines = stdout.split("\n")
    first = next((i for i, l in enumerate(lines) if l.startswith("mu=")), None)
    if first is None:
        return None
    return "\n".join(lines[first:]).rstrip("\n") + "\n"


def run_demo(root, grainsweep):
    with tempfile.TemporaryDirectory(prefix="gs-docs-") as tmp:
        ran = subprocess.run([grainsweep, "run", str(root / "examples/quick.json")], cwd=tmp,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if ran.returncode != 0:
            sys.exit(f"grainsweep run examples/quick.json failed ({ran.returncode}):\n{ran.stderr}")
        return ran.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", required=True, type=pathlib.Path)
    ap.add_argument("--grainsweep", help="the binary whose demo output the docs must show")
    ap.add_argument("--output", type=pathlib.Path, help="a saved standard output of the demo")
    ap.add_argument("--links-only", action="store_true")
    args = ap.parse_args()
    root = args.root.resolve()
    # The demo runs first and the docs are read after it, so that an edit made meanwhile counts.
    stdout = None
    if not args.links_only:
        if args.output:
            stdout = args.output.read_text(encoding="utf-8")
        elif args.grainsweep:
            stdout = run_demo(root, args.grainsweep)
        else:
            sys.exit("need --grainsweep BIN, --output FILE or --links-only")
    docs = [root / "README.md"] + sorted((root / "docs").glob("*.md"))
    problems, demo_blocks, spec_blocks = [], [], []
    for doc in docs:
        prose, blocks = split_code(doc.read_text(encoding="utf-8").split("\n"))
        check_links(doc, prose, problems)
        for number, marker, text in blocks:
            m = MARK.match(marker.strip())
            if not m:
                continue
            if m.group(2):
                spec_blocks.append(doc)
                want = (root / m.group(2)).read_text(encoding="utf-8")
                if text != want:
                    problems.append(f"{doc}:{number}: the block is not {m.group(2)} as it is now")
            else:
                demo_blocks.append((doc, number, text))
    if root / "README.md" not in spec_blocks:
        problems.append("README.md shows no spec marked <!-- spec: examples/quick.json -->")
    if not any(doc == root / "README.md" for doc, _, _ in demo_blocks):
        problems.append("README.md shows no demo output marked <!-- demo-output -->")
    if stdout is not None:
        table = fit_table(stdout)
        if table is None:
            problems.append(f"the demo printed no fit table:\n{stdout}")
        for doc, number, text in demo_blocks:
            if text != table:
                problems.append(f"{doc}:{number}: the demo's fits are not these; it prints now:\n"
                                f"{table}")
    for p in problems:
        print(p)
    print(f"check_docs: {len(docs)} files, {len(spec_blocks)} spec blocks, "
          f"{len(demo_blocks)} demo blocks, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

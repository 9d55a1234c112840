#!/usr/bin/env python3
"""What `apt-get install` of PACKAGES would fetch and install on a bare Debian 12 machine.

A bare machine is approximated by this machine's dpkg status cut down to the packages of
priority required or important and what they depend on (about what a debian:12 image holds);
apt-get then simulates the install against it (-s: nothing is installed or downloaded).

usage: scripts/install_size.py [--recommends] PACKAGE...
  e.g. scripts/install_size.py $(scripts/setup.sh --list) nodejs npm
"""
import re
import subprocess
import sys
import tempfile


def paragraphs():
    text = open("/var/lib/dpkg/status", encoding="utf-8").read()
    for p in text.split("\n\n"):
        if p.strip():
            fields = dict(re.findall(r"^([\w-]+): ?(.*(?:\n .*)*)", p, re.M))
            yield fields, p


def bare_status():
    db, provides = {}, {}
    for fields, p in paragraphs():
        db.setdefault(fields["Package"], []).append((fields, p))
        for entry in re.split(r",\s*", fields.get("Provides", "")):
            if entry:
                provides.setdefault(entry.split()[0], fields["Package"])
    seeds = [n for n, v in db.items() for f, _ in v
             if f.get("Priority") in ("required", "important") or f.get("Essential") == "yes"]
    keep, stack = set(), list(seeds)
    while stack:
        name = stack.pop()
        if name in keep or name not in db:
            continue
        keep.add(name)
        for fields, _ in db[name]:
            for field in ("Depends", "Pre-Depends"):
                for alternatives in re.split(r",\s*", fields.get(field, "")):
                    for alt in alternatives.split("|"):
                        dep = alt.strip().split(" ")[0].split(":")[0]
                        if dep in db or dep in provides:
                            stack.append(dep if dep in db else provides[dep])
                            break
    return "\n\n".join(p for n in sorted(keep) for _, p in db[n]) + "\n\n", len(keep)


def main():
    args = sys.argv[1:]
    recommends = "--recommends" in args
    packages = [a for a in args if a != "--recommends"]
    if not packages:
        sys.exit(__doc__)
    status, base = bare_status()
    with tempfile.NamedTemporaryFile("w", suffix=".status") as f:
        f.write(status)
        f.flush()
        sim = subprocess.run(
            ["apt-get", "-s", "-o", f"Dir::State::status={f.name}", "-o", "Debug::NoLocking=1",
             "install"] + ([] if recommends else ["--no-install-recommends"]) + packages,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    names = re.findall(r"^Inst (\S+)", sim.stdout, re.M)
    if sim.returncode != 0 or not names:
        sys.exit(sim.stdout)
    show = subprocess.run(["apt-cache", "show", "--no-all-versions"] + names,
                          stdout=subprocess.PIPE, text=True).stdout
    download = sum(int(x) for x in re.findall(r"^Size: (\d+)", show, re.M))
    installed = sum(int(x) for x in re.findall(r"^Installed-Size: (\d+)", show, re.M))
    print(f"{len(names)} packages on a base of {base}, {download / 1e6:.0f} MB to download, "
          f"{installed / 1e3:.0f} MB installed ({'with' if recommends else 'without'} recommends)")


if __name__ == "__main__":
    main()

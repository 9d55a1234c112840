#!/usr/bin/env python3
"""Fails when an #include crosses an arrow of scheduler/arrows.txt.

Usage: arrows_check.py SOURCE_DIR. Prints every forbidden include (file:line, the header, the
rule) and every listed crossing that is no longer in the code; exit 1 if there is any.
"""
import os
import re
import sys


def room_of(path):
    parts = path.split("/")
    return parts[0] if parts[0] in ("base", "engine") else parts[1]


def room_of_include(header, including_room):
    head = header.split("/")[0]
    if "/" not in header:
        return including_room  # a header beside the file: its own room
    return {"dem": "engine"}.get(head, head)


def read_rules(path):
    rules, crossings = {}, set()
    for line in open(path, encoding="utf-8"):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "->" in line:
            f, room = (x.strip() for x in line.split("->"))
            crossings.add((f, room))
            continue
        room, _, allowed = line.partition(":")
        rules[room.strip()] = set(allowed.split())
    return rules, crossings


def main():
    src = sys.argv[1]
    rules, crossings = read_rules(os.path.join(src, "scheduler", "arrows.txt"))
    found, problems = set(), []
    for top in ("base", "engine", "scheduler"):
        for root, _, files in os.walk(os.path.join(src, top)):
            for name in sorted(files):
                if not name.endswith((".h", ".cpp")):
                    continue
                rel = os.path.relpath(os.path.join(root, name), src)
                room = room_of(rel)
                if room not in rules:
                    problems.append(f"{rel}: room '{room}' is not in scheduler/arrows.txt")
                    continue
                for n, text in enumerate(open(os.path.join(src, rel), encoding="utf-8"), 1):
                    m = re.match(r'\s*#include "([^"]+)"', text)
                    if not m:
                        continue
                    target = room_of_include(m.group(1), room)
                    if target == room or target in rules[room]:
                        continue
                    if (rel, target) in crossings:
                        found.add((rel, target))
                        continue
                    problems.append(f'{rel}:{n}: includes "{m.group(1)}": {room} may not reach '
                                    f"into {target} (scheduler/arrows.txt)")
    for f, room in sorted(crossings - found):
        problems.append(f"{f} -> {room}: listed as a crossing in scheduler/arrows.txt but no "
                        "longer in the code: remove the line")
    for p in problems:
        print(p)
    print(f"arrows: {len(problems)} problems, {len(found)} listed crossings left")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

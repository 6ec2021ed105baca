"""Fail unless the installed versions are exactly those a constraints file pins."""

import sys
from importlib.metadata import version

pins = {}
for line in open(sys.argv[1], encoding="utf-8"):
    line = line.split("#")[0].strip()
    if line:
        name, _, pinned = line.partition("==")
        pins[name.strip()] = pinned.strip()
wrong = {name: (pinned, version(name)) for name, pinned in pins.items() if version(name) != pinned}
if wrong:
    sys.exit(f"installed versions differ from {sys.argv[1]} (pinned, installed): {wrong}")
print("lowest versions installed:", ", ".join(f"{n}=={v}" for n, v in pins.items()))

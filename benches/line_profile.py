#!/usr/bin/env python3
"""Instructions per sample by source line of this workspace, with inlining resolved.

callgrind charges an inlined function's instructions to the inlined function's own lines
(nalgebra's operators, core's iterators), so a generic filter's per-sample code shows as
`arith.rs` and `clone.rs`. This script reads a callgrind profile taken with
`--dump-instr=yes`, asks `addr2line -i` for each instruction address's inline chain, and
charges the instruction's cost to the innermost frame that lies in this workspace's
`crates/` (file:line). The profile must come from a build with line tables:

    CARGO_PROFILE_RELEASE_DEBUG=line-tables-only cargo build --release -p triaid-cli \\
        --target-dir target/profile
    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=cg.out \\
        target/profile/release/triaid eval --filters eskf RECORDING
    python3 benches/line_profile.py cg.out target/profile/release/triaid SAMPLES [FUNCTION] [N]

SAMPLES divides the counts (the recording's rows); FUNCTION keeps only functions whose
symbol holds it (default `Eskf`); N lines are printed (default 60), then the total per file.
"""

import collections
import re
import subprocess
import sys


def costs_by_address(path, function):
    """Self cost per instruction address, in functions whose name holds `function`."""
    costs = collections.Counter()
    names = {}
    fn = ""
    addr = 0
    positions = 1
    skip_call_line = False

    def name(text):
        m = re.match(r"\((\d+)\)(?: (.*))?", text)
        if not m:
            return text
        if m.group(2):
            names[m.group(1)] = m.group(2)
        return names.get(m.group(1), text)

    for line in open(path):
        line = line.rstrip("\n")
        if line.startswith("positions:"):
            positions = len(line.split()) - 1
        elif line.startswith("fn="):
            fn = name(line[3:])
        elif line.startswith("cfn="):
            name(line[4:])
        elif line.startswith("calls="):
            # The next cost line is the call's inclusive cost: not this function's own.
            skip_call_line = True
        elif line and line[0] in "0123456789+-*":
            parts = line.split()
            p = parts[0]
            if p.startswith("0x"):
                addr = int(p, 16)
            elif p[0] in "+-":
                step = int(p[1:], 16) if p[1:].startswith("0x") else int(p[1:])
                addr += step if p[0] == "+" else -step
            if skip_call_line:
                skip_call_line = False
                continue
            if len(parts) > positions and function in fn:
                costs[addr] += int(parts[positions])
    return costs


def inline_chains(binary, addresses):
    """Each address's frames, innermost first, as `path:line` strings."""
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-f", "-C", "-e", binary] + [hex(a) for a in addresses],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")
    chains = {}
    current = None
    i = 0
    while i < len(out):
        if out[i].startswith("0x"):
            current = int(out[i], 16)
            chains[current] = []
            i += 1
        elif current is not None and i + 1 < len(out):
            chains[current].append(out[i + 1])  # (the function name is out[i])
            i += 2
        else:
            i += 1
    return chains


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    profile, binary, samples = sys.argv[1], sys.argv[2], float(sys.argv[3])
    function = sys.argv[4] if len(sys.argv) > 4 else "Eskf"
    shown = int(sys.argv[5]) if len(sys.argv) > 5 else 60
    costs = costs_by_address(profile, function)
    chains = inline_chains(binary, sorted(costs))
    by_line = collections.Counter()
    for addr, cost in costs.items():
        where = "?"
        for frame in chains.get(addr, []):
            if "/crates/" in frame:
                where = frame.split("/crates/")[1].split(" ")[0]
                break
        by_line[where] += cost
    print(f"total {sum(costs.values()) / samples:.0f} per sample")
    for where, cost in by_line.most_common(shown):
        print(f"{cost / samples:8.1f} {where}")
    by_file = collections.Counter()
    for where, cost in by_line.items():
        by_file[where.split(":")[0]] += cost
    print("\nper file")
    for where, cost in by_file.most_common():
        print(f"{cost / samples:8.1f} {where}")


if __name__ == "__main__":
    main()

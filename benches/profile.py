#!/usr/bin/env python3
"""Executed instructions by function and source line, from QEMU's log of executed blocks.

    python3 benches/profile.py DISASSEMBLY EXEC_LOG [FUNCTION]

DISASSEMBLY is `llvm-objdump -d -l --no-show-raw-insn` of the firmware; EXEC_LOG the log of
`-d exec,nochain` with `-singlestep`: one instruction a translation block, so each entry is one
instruction executed and the count is exact (counting a block from its start to its first
branch overcounts: under `-icount` QEMU ends a block at an access to a device's register and
runs it again). Counts are per control step: the executions of `Configured::step`'s first
instruction. benches/profile.sh runs it all.

With ELF=the firmware (and llvm-symbolizer), it also counts by function with what is inlined
into it (every function in an instruction's inlining chain), so the cost of a law's update
inside the step is read whole. With RUN_JSON=the run's `--json` summary, it sets the firmware's
own count of its computation beside the total: the difference is the link.
"""
import collections
import json
import os
import re
import subprocess
import sys

STEP = "Configured4step"


def disassembly(path):
    """(address -> (mnemonic, operands, function, source line)), sorted addresses."""
    insns, func, src, data = {}, None, None, False
    for line in open(path):
        head = re.match(r"^([0-9a-f]+) <(.+)>:$", line)
        if head:
            name = head.group(2)
            if not name.startswith("$"):
                func = name
            data = name == "$d"
            continue
        if line.startswith("; ") and ":" in line:
            src = line[2:].strip()
            continue
        body = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if body and not data:
            insns[int(body.group(1), 16)] = (body.group(2), body.group(3), func, src)
    return insns, sorted(insns)


def main():
    insns, order = disassembly(sys.argv[1])
    only = sys.argv[3] if len(sys.argv) > 3 else None
    executed = collections.Counter()
    for line in open(sys.argv[2]):
        m = re.search(r"\[[0-9a-f]+/([0-9a-f]+)/", line)
        if m:
            executed[int(m.group(1), 16)] += 1
    entry = next(a for a in order if STEP in (insns[a][2] or ""))
    steps = max(executed[entry], 1)
    by_func, by_line = collections.Counter(), collections.Counter()
    # (An address the disassembly does not list as an instruction is left out.)
    executed = collections.Counter({pc: n for pc, n in executed.items() if pc in insns})
    for pc, n in executed.items():
        _, _, func, src = insns[pc]
        by_func[func] += n
        if only is None or only in (func or ""):
            by_line[src] += n
    total = sum(by_func.values())
    print(f"{steps} control steps logged; {total / steps:.0f} instructions a step in all "
          "(the link, the frames, the CRC and the control step)")
    if os.environ.get("RUN_JSON"):
        link = json.load(open(os.environ["RUN_JSON"])).get("link") or {}
        if link.get("tick_steps") and link.get("instructions_per_tick"):
            own = link["ticks"] / link["tick_steps"] * link["instructions_per_tick"]
            print(f"the firmware's own count of its computation {own:.0f} a step (mean over the "
                  f"run); the link, the rest: {total / steps - own:.0f}")
    print("\nper step | function")
    for f, n in by_func.most_common(15):
        print(f"{n / steps:8.0f} | {f}")
    print("\nper step | source line" + (f" (in {only})" if only else ""))
    for s, n in by_line.most_common(int(os.environ.get("TOP", "30"))):
        print(f"{n / steps:8.0f} | {s}")
    if os.environ.get("ELF"):
        inlined(os.environ["ELF"], executed, steps)


def readable(name):
    """A legacy-mangled Rust path as source spells it (llvm-symbolizer leaves the escapes)."""
    name = re.sub(r"::h[0-9a-f]{16}$", "", name)
    for code, text in (("$LT$", "<"), ("$GT$", ">"), ("$C$", ","), ("$u20$", " "),
                       ("$RF$", "&"), ("$BP$", "*"), ("..", "::")):
        name = name.replace(code, text)
    return name[1:] if name.startswith("_<") else name


def inlined(elf, counts, steps):
    """Instructions per step by function, with everything inlined into it."""
    addresses = sorted(counts)
    out = subprocess.run(
        ["llvm-symbolizer", f"--obj={elf}", "--inlines", "--functions=linkage", "--demangle"],
        input="".join(f"0x{a:x}\n" for a in addresses),
        capture_output=True, text=True, check=True).stdout
    chains = out.split("\n\n")
    by_chain = collections.Counter()
    for a, chain in zip(addresses, chains):
        names = {readable(n) for n in chain.strip().split("\n")[0::2]}
        for name in names:
            by_chain[name] += counts[a]
    print("\nper step | function, with what is inlined into it")
    for f, n in by_chain.most_common(int(os.environ.get("TOP", "30"))):
        print(f"{n / steps:8.0f} | {f}")


if __name__ == "__main__":
    main()

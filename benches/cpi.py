#!/usr/bin/env python3
"""Cycles per instruction a Cortex-M4F needs on the firmware's control step, modelled.

A static model, not a measurement: every instruction of the step's code (`Configured::step`,
into which the linker inlined the estimator, the laws and the allocation, and the functions it
calls, transitively) is costed with the Cortex-M4 Technical Reference Manual's cycle counts
(ARM DDI 0439, section 3.3, and the FPU's, section 7.2), each instruction counted once, as if
all ran equally often. Two bounds: `low` with every load pipelined behind another, every
branch not taken or predicted (1 + 1 cycles when taken), the ART accelerator hiding the flash's
wait states; `high` with loads at 2 cycles, taken branches refilling the pipeline (1 + 3), and
one fetch in eight (a 128-bit flash line per eight 16-bit instructions) missing the ART's
cache at 5 wait states. A board's DWT count (the firmware reports it) replaces the model.

    python3 benches/cpi.py FIRMWARE.elf      (needs llvm-objdump)
"""
import re
import subprocess
import sys

ROOT = "Configured4step"


def functions(elf):
    """{name: [(mnemonic, operands)]} from the disassembly."""
    text = subprocess.run(["llvm-objdump", "-d", "--no-show-raw-insn", elf],
                          capture_output=True, text=True, check=True).stdout
    out, name, data = {}, None, False
    for line in text.splitlines():
        head = re.match(r"^[0-9a-f]+ <(.+)>:$", line)
        if head:
            # `$t` and `$d` mark Thumb code and literal data inside the function.
            if not head.group(1).startswith("$"):
                name = head.group(1)
                out[name] = []
            data = head.group(1) == "$d"
            continue
        if data:
            continue
        body = re.match(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$", line)
        if body and name in out:
            out[name].append((body.group(1), body.group(2)))
    return out


def reachable(funcs):
    root = next(n for n in funcs if ROOT in n)
    seen, todo = set(), [root]
    while todo:
        n = todo.pop()
        if n in seen or n not in funcs:
            continue
        seen.add(n)
        for m, ops in funcs[n]:
            call = re.search(r"<([^+>]+)>", ops)
            if m.startswith("bl") and call:
                todo.append(call.group(1))
    return seen


def cost(m, ops):
    """(low, high) cycles of one instruction."""
    base = re.sub(r"(eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)?(\.w|\.n)?$", "", m)
    if m.startswith("it"):
        return 0, 1  # folded into the next instruction, or not
    if base in ("vdiv.f32", "vsqrt.f32"):
        return 14, 14
    if base in ("vmla.f32", "vmls.f32", "vnmla.f32", "vnmls.f32"):
        return 3, 3
    if base in ("vldr", "vstr"):
        return 1, 2
    if base in ("vpush", "vpop", "vldmia", "vstmia", "vldmdb", "vstmdb", "ldm", "stm",
                "push", "pop", "ldmia", "stmia", "stmdb", "ldmdb"):
        regs = ops.count(",") + 1
        return 1 + regs, 1 + regs + (3 if "pc" in ops else 0)
    if base.startswith(("ldr", "str")):
        return 1, 2
    if base in ("udiv", "sdiv"):
        return 2, 12
    if base in ("vmrs", "vmsr", "vmov"):
        return 1, 2
    if base in ("b", "bl", "blx", "bx") or (m.startswith("b") and len(base) <= 3) or base.startswith(("cbz", "cbnz")):
        return 2, 4
    return 1, 1


def main():
    elf = sys.argv[1]
    funcs = functions(elf)
    names = reachable(funcs)
    instructions = [(m, o) for n in names for m, o in funcs[n]]
    low = sum(cost(m, o)[0] for m, o in instructions)
    high = sum(cost(m, o)[1] for m, o in instructions)
    n = len(instructions)
    high += n / 8 * 5
    print(f"{n} instructions in {len(names)} functions of the step: {low / n:.2f} to "
          f"{high / n:.2f} cycles per instruction (static, each instruction once)")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Where the firmware's controller steps spend their instructions (a development tool).

Runs the release firmware under QEMU with an execution trace (`-d in_asm,exec,nochain`,
through a FIFO), counts the instructions executed inside `timed_step` (the timed controller
step) per step and per address, maps the addresses to source lines with
`arm-none-eabi-addr2line -i` (Debian's binutils-arm-none-eabi) and prints the steps'
instructions by phase (kinematics, tasks, solve, memcpy/memset, libm) and by core file.

    cargo build --release --target thumbv7em-none-eabihf && ./profile.py
"""

import collections
import os
import re
import subprocess
import sys
import tempfile
import threading

HERE = os.path.dirname(os.path.abspath(__file__))
ELF = os.path.join(HERE, "target/thumbv7em-none-eabihf/release/tpik-firmware")
QEMU = (
    "qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none"
    " -semihosting-config enable=on,target=native -icount shift=0 -d in_asm,exec,nochain"
).split()


def symbol(name):
    """(start, end) of the first symbol whose demangled name contains `name`."""
    out = subprocess.run(
        ["arm-none-eabi-nm", "-S", "-C", ELF], capture_output=True, text=True, check=True
    ).stdout
    for line in out.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and parts[2] in "tT" and name in parts[3]:
            start, size = int(parts[0], 16), int(parts[1], 16)
            return start, start + size
    sys.exit(f"no symbol {name} in {ELF}")


def trace(log, step, caller):
    """Per-address counts inside the step, and each step's total."""
    blocks, counts, steps = {}, collections.Counter(), []
    block, on, total = None, False, 0
    with open(log, errors="replace") as f:
        for line in f:
            if line.startswith("Trace"):
                i = line.index("[")
                pc = int(line[i + 10 : i + 18], 16)
                if pc == step[0] and not on:
                    on, total = True, 0
                elif on and caller[0] <= pc < caller[1]:
                    on = False
                    steps.append(total)
                if on:
                    for a in blocks.get(pc, ()):
                        counts[a] += 1
                    total += len(blocks.get(pc, ()))
            elif line.startswith("IN:"):
                block = []
            elif block is not None and line.startswith("0x"):
                block.append(int(line[2:10], 16))
            elif block is not None and not line.strip():
                if block:
                    blocks[block[0]] = block
                block = None
    return counts, steps


def chains(addresses):
    """address -> [(function, file:line)], innermost first."""
    out = subprocess.run(
        ["arm-none-eabi-addr2line", "-f", "-i", "-a", "-C", "-e", ELF],
        input="\n".join(hex(a) for a in addresses),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")
    result, current, i = {}, None, 0
    while i < len(out):
        if re.fullmatch(r"0x[0-9a-f]+", out[i]):
            current = int(out[i], 16)
            result[current] = []
            i += 1
        elif current is not None and out[i] and i + 1 < len(out):
            result[current].append((out[i], out[i + 1]))
            i += 2
        else:
            i += 1
    return result


def phase(chain):
    core = [f.split("tpik-core/src/")[1].split(":")[0] for _, f in chain if "tpik-core/src/" in f]
    leaf = chain[0][0] if chain else "?"
    if not core and re.search(r"mem(cpy|set|clr|move)|copy_forward|set_bytes|offset", leaf):
        return "memcpy/memset (compiler-builtins)", None
    if not core and "libm" in leaf:
        return "libm (libm-m4f, compiler-builtins)", None
    outer = next((f for f in reversed(core) if not f.startswith("controller.rs")), None)
    inner = core[0] if core else None
    if outer is None:
        return ("controller glue" if core else "other"), inner
    for prefix, name in [
        ("model/kinematics", "kinematics"),
        ("tasks/", "tasks"),
        ("model/manipulability", "tasks"),
        ("activation", "tasks"),
        ("hierarchy/", "solve"),
        ("linalg/", "solve"),
        ("regularization", "solve"),
        ("transition", "controller glue"),
    ]:
        if outer.startswith(prefix):
            return name, inner
    return "other core", inner


def main():
    step, caller = symbol("timed_step"), symbol("__cortex_m_rt_main")
    with tempfile.TemporaryDirectory() as d:
        fifo = os.path.join(d, "trace")
        os.mkfifo(fifo)
        result = {}
        reader = threading.Thread(target=lambda: result.update(r=trace(fifo, step, caller)))
        reader.start()
        subprocess.run(QEMU + ["-D", fifo, "-kernel", ELF], stdout=subprocess.DEVNULL, check=True)
        reader.join()
    counts, steps = result["r"]
    where = chains(sorted(counts))
    phases, files = collections.Counter(), collections.Counter()
    for a, c in counts.items():
        p, f = phase(where.get(a, []))
        phases[p] += c
        if p == "solve" and f:
            files[f] += c
    total = sum(counts.values())
    print(f"{len(steps)} steps, {total} instructions ({total // max(len(steps), 1)} a step)")
    print("per step:", " ".join(str(s) for s in steps))
    for name, c in phases.most_common():
        print(f"{100 * c / total:5.1f} %  {name}")
    print("the solve, by the innermost core file:")
    for name, c in files.most_common(8):
        print(f"{100 * c / total:5.1f} %    {name}")


if __name__ == "__main__":
    main()

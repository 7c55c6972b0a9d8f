#!/usr/bin/env python3
"""The portable build's proof that only the run-time-selected kernels use AVX.

The AVX2, AVX-512 and AVX-512 bf16 kernels are compiled with -mavx2/-mavx512f/-mavx512bf16 in
their own translation units.
Were any inline or template function compiled there also used by the baseline path, the linker
could keep that copy for both, and a CPU without AVX would die of SIGILL. So:

  1. the kernel objects in the model library define no global or weak symbol outside their own
     namespace (trajpred::kernels::avx2 / ::avx512 / ::avx512bf16), and
  2. in every binary given, every function that contains a VEX- or EVEX-encoded instruction
     belongs to one of those namespaces.

usage: isa_symbols_test.py LIBTRAJPRED_MODEL.a BINARY...
"""
import re
import subprocess
import sys

KERNEL_NAMESPACES = ("trajpred::kernels::avx2::", "trajpred::kernels::avx512::",
                     "trajpred::kernels::avx512bf16::")
KERNEL_OBJECTS = {"forward_avx2.cc.o": "trajpred::kernels::avx2::",
                  "forward_avx512.cc.o": "trajpred::kernels::avx512::",
                  "forward_avx512bf16.cc.o": "trajpred::kernels::avx512bf16::"}
# Mnemonics beginning with "v" that are not vector instructions (virtualisation, segment checks).
NOT_VEX = re.compile(r"^(verr|verw|vmcall|vmlaunch|vmresume|vmxoff|vmxon|vmread|vmwrite|vmptrld|"
                     r"vmptrst|vmclear|vmfunc|vmrun|vmload|vmsave|vmmcall)$")
NM_LINE = re.compile(r"^.*:([^:/]+\.o):[0-9a-f]* \S (.*)$")
FUNCTION = re.compile(r"^[0-9a-f]+ <(.*)>:$")
INSTRUCTION = re.compile(r"^\s+[0-9a-f]+:\s+(\S+)")
# A kernel function's qualified name, after an optional return type (templates print one).
IN_KERNELS = re.compile(r"(^|\s)trajpred::kernels::(avx2|avx512|avx512bf16)::")


def in_kernels(function):
    """Whether a demangled function name is in a kernel namespace (not merely mentions one)."""
    name = function.replace("(anonymous namespace)", "anonymous")
    return bool(IN_KERNELS.search(name.split("(")[0]))


def run(*args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def check_kernel_objects(archive):
    problems = []
    seen = set()
    for line in run("nm", "-C", "-A", "--defined-only", "-g", archive).splitlines():
        # "archive:member:address type symbol"
        m = NM_LINE.match(line)
        if not m or m.group(1) not in KERNEL_OBJECTS:
            continue
        member, symbol = m.group(1), m.group(2)
        seen.add(member)
        if not symbol.startswith(KERNEL_OBJECTS[member]):
            problems.append(f"{member} defines {symbol!r} outside {KERNEL_OBJECTS[member]}")
    for member in KERNEL_OBJECTS:
        if member not in seen:
            problems.append(f"{archive} has no {member} (was the library rebuilt?)")
    return problems


def check_binary(path):
    problems = {}
    function = None
    for line in run("objdump", "-d", "-C", "-w", "--no-show-raw-insn", path).splitlines():
        m = FUNCTION.match(line)
        if m:
            function = m.group(1)
            continue
        m = INSTRUCTION.match(line)
        if not m or function is None:
            continue
        mnemonic = m.group(1)
        if mnemonic.startswith("v") and not NOT_VEX.match(mnemonic):
            if not in_kernels(function):
                problems.setdefault(function, mnemonic)
    return [f"{path}: {f} uses {insn}" for f, insn in sorted(problems.items())]


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    problems = check_kernel_objects(argv[1])
    for binary in argv[2:]:
        problems += check_binary(binary)
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} AVX uses outside the run-time-selected kernels")
        return 1
    print(f"only {' and '.join(KERNEL_NAMESPACES)} use AVX in {', '.join(argv[1:])}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

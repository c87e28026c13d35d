"""Registers per thread, stack frame and code size of every kernel in CUDA cubins (for example the
ones ``benchmarks/aot_build.py`` writes), read from the ELF file itself: no CUDA toolkit needed.

    python benchmarks/cubin_resources.py .device/warpcache/*/*/*.cubin

Registers come from the global ``.nv.info`` section (EIATTR_REGCOUNT, 0x2f), the stack frame from
EIATTR_MIN_STACK_SIZE (0x12; spilled registers and locals live there, in local memory), the code
size from the kernel's ``.text`` section. A thread of 255 registers leaves room for 256 threads on an
SM of 65 536 registers (12.5 % occupancy on Hopper's 2048).
"""
import struct
import sys

REGCOUNT, MIN_STACK = 0x2F, 0x12
EIFMT_SVAL, EIFMT_HVAL = 0x04, 0x03


def sections(data):
    """(name, offset, size) of every ELF64 section."""
    (shoff,) = struct.unpack_from("<Q", data, 0x28)
    entsize, count, strndx = struct.unpack_from("<HHH", data, 0x3A)
    raw = [struct.unpack_from("<IIQQQQII", data, shoff + i * entsize) for i in range(count)]
    names = raw[strndx][4]

    def name(o):
        return data[names + o:data.index(b"\0", names + o)].decode()
    return [(name(s[0]), s[4], s[5]) for s in raw]


def attributes(blob):
    """(attribute, value bytes or int) of one .nv.info section."""
    i, out = 0, []
    while i + 4 <= len(blob):
        fmt, attr, size = blob[i], blob[i + 1], struct.unpack_from("<H", blob, i + 2)[0]
        if fmt == EIFMT_SVAL:
            out.append((attr, blob[i + 4:i + 4 + size]))
            i += 4 + size
        else:
            out.append((attr, size if fmt == EIFMT_HVAL else None))
            i += 4
    return out


def resources(path):
    """{registers, stack_bytes, code_bytes} of the kernels in one cubin (the largest of each)."""
    data = open(path, "rb").read()
    regs = stack = code = 0
    for name, off, size in sections(data):
        if name == ".nv.info":
            for attr, val in attributes(data[off:off + size]):
                if isinstance(val, bytes) and len(val) == 8:
                    if attr == REGCOUNT:
                        regs = max(regs, struct.unpack_from("<II", val)[1])
                    elif attr == MIN_STACK:
                        stack = max(stack, struct.unpack_from("<II", val)[1])
        elif name.startswith(".text."):
            code = max(code, size)
    return dict(registers=regs, stack_bytes=stack, code_bytes=code)


def main():
    print(f"{'cubin':64s} {'registers':>9s} {'stack B':>8s} {'code B':>9s}")
    for path in sys.argv[1:]:
        r = resources(path)
        print(f"{path.split('/')[-1][:64]:64s} {r['registers']:9d} {r['stack_bytes']:8d} {r['code_bytes']:9d}")


if __name__ == "__main__":
    main()

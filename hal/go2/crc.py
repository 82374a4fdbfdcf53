"""The unitree_sdk2 CRC-32 that the Go2 requires on every LowCmd (and sets on every LowState).

What the SDK computes (``crc32_core((uint32_t*)&msg, (sizeof(msg) >> 2) - 1)``): the C struct image is read as
little-endian 32-bit words, every word except the last (the crc word itself), and each word is shifted in MSB first
through a CRC register with poly 0x04C11DB7, init 0xFFFFFFFF, no reflection and no final xor. That is CRC-32/MPEG-2
over the byte stream in which every 4-byte word is byte-swapped to big-endian.

Why zlib: a Python loop over a 256-entry table costs ~130 µs per 808-byte LowCmd on the 2-core test machine, too much
for a 500 Hz republish loop. zlib's C ``crc32`` is the *reflected* variant of the same polynomial. Feeding it the
bit-mirrored words (each 32-bit word with its 32 bits reversed, stored little-endian) makes it shift the original bits
MSB first; its register then holds the mirror of the MPEG-2 register, so ``sdk = bitrev32(~zlib.crc32(mirrored))``.
Mirroring is ``bytes.translate`` (mirror each byte) plus ``array.byteswap`` (reverse the bytes of each word), both C.
Measured per 808-byte LowCmd (median / p99, 2-core test machine): this 1.6-2.3 / 2.5-3.0 µs (LowState 2.2 / 2.5); a
numpy fancy-index variant 6.9 / 9.4 µs; the 256-entry table loop 129 / 189 µs; the SDK bit loop (``crc32_reference``,
the test oracle) 1.8 ms.
"""

from __future__ import annotations

import array
import sys
import zlib

import numpy as np

POLY = 0x04C11DB7
INIT = 0xFFFFFFFF

# Known answers (checked against the SDK's own crc_amd64.so per the prior-art notes, and against crc32_reference):
# - the all-zero default LowCmd_ C image (812 bytes):
CRC_LOWCMD_ZERO = 0x4B5A4880
# - the SDK's InitLowCmd: head FE EF, level_flag 0xFF, gpio 0, and ALL 20 motor slots (not only the 12 legs) with
#   mode 0x01, q = PosStopF 2.146e9, dq = VelStopF 16000.0, tau = kp = kd = 0; everything else zero. (Mode 0x01 on the
#   12 legs only, with the stop sentinels on all 20, gives 0xF4B8577B instead; with everything on 12 only, 0x338061F2.)
CRC_LOWCMD_INIT = 0x06E577CD

# Byte -> the byte with its 8 bits mirrored (a bytes.translate table).
_BITREV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
assert array.array("I").itemsize == 4 and sys.byteorder == "little", "crc.py assumes 32-bit little-endian words"


def _bitrev32(x: int) -> int:
    """Mirror the 32 bits of ``x``."""
    return int.from_bytes(x.to_bytes(4, "little").translate(_BITREV8), "big")


def crc32_words(data: bytes | bytearray | memoryview) -> int:
    """The SDK CRC over ``data`` taken as little-endian 32-bit words (``len(data)`` must be a multiple of 4).

    Pass exactly the words to cover: for a struct image that is everything but its final crc word.
    """
    raw = bytes(data)
    if len(raw) % 4:
        raise ValueError(f"CRC input must be whole 32-bit words, got {len(raw)} bytes")
    words = array.array("I", raw.translate(_BITREV8))  # every byte mirrored ...
    words.byteswap()  # ... and the bytes of every word reversed = every 32-bit word mirrored
    return _bitrev32(zlib.crc32(words) ^ 0xFFFFFFFF)


def crc32_struct(image: bytes | bytearray | memoryview | np.ndarray) -> int:
    """The SDK CRC of a whole C struct image: all 32-bit words except the final crc word."""
    view = memoryview(image).cast("B")  # type: ignore[arg-type]  # ndarray exports the buffer protocol
    return crc32_words(view[: (len(view) // 4 - 1) * 4])


def crc32_reference(data: bytes) -> int:
    """The SDK's own bit-by-bit algorithm over little-endian words. Slow (~2 ms per LowCmd); the test oracle."""
    crc = INIT
    for word in np.frombuffer(data, dtype="<u4").tolist():
        bit = 1 << 31
        for _ in range(32):
            if crc & 0x80000000:
                crc = ((crc << 1) & 0xFFFFFFFF) ^ POLY
            else:
                crc = (crc << 1) & 0xFFFFFFFF
            if word & bit:
                crc ^= POLY
            bit >>= 1
    return crc

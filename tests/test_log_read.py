"""Reading damaged trial logs back: every damage is a SoftsimError at the file, or (for a file
that was not closed) the reading of its whole records; never a decoder's own exception.

A real small log (12 steps, every step sampled, 16 KiB chunks: about 110 records) is cut at
many offsets and has bytes flipped at many offsets: each record's opcode, length and body, the
chunks' headers and compressed data, the magics, the summary and the footer.
"""

from __future__ import annotations

import random
import struct

import numpy as np
import pybullet as p
import pytest

from softsim.errors import SoftsimError
from softsim.log.mcap_log import McapTrialLogger
from softsim.log.mcap_read import read_trial_log
from test_log_mcap import build_scene, drive

MAGIC = b"\x89MCAP0\r\n"
CHUNK = 0x06
FOOTER_AND_MAGIC = 9 + 20 + 8


@pytest.fixture(scope="module")
def small_logs(tmp_path_factory):
    """A closed log, the same log as it was on disk before ``on_end`` (not closed), and the
    closed one read back."""
    folder = tmp_path_factory.mktemp("read")
    scene = build_scene(folder)
    try:
        logger = McapTrialLogger(folder / "small.mcap", sample_period_s=0.0, chunk_size_bytes=16 * 1024)
        drive(scene, logger, steps=12, end=False)
        unclosed = logger.path.read_bytes()  # what a killed process leaves: the chunks closed so far
        logger.on_end("success", "placed in the box", {"sim_time_s": scene.solver.time_s})
    finally:
        p.disconnect(scene.client)
    closed = logger.path.read_bytes()
    assert closed.startswith(unclosed[:-1]) and not unclosed.endswith(MAGIC)
    return folder, closed, unclosed, read_trial_log(logger.path)


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of every top-level record of a closed file."""
    found, offset = [], len(MAGIC)
    while offset < len(data) - len(MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, offset)
        found.append((offset, opcode, length))
        offset += 9 + length
    assert offset == len(data) - len(MAGIC)
    return found


def read(path, data: bytes):
    """("error", the SoftsimError) or ("read", the log); any other exception fails the test."""
    path.write_bytes(data)
    try:
        return "read", read_trial_log(path)
    except SoftsimError as error:
        assert error.location.file == path and str(path) in str(error)
        return "error", error


def assert_a_prefix_of(log, full) -> None:
    """``log`` holds the first samples, events and metadata records of ``full``, unchanged."""
    n = len(log.time_s)
    assert not log.complete and n <= len(full.time_s)
    assert np.array_equal(log.time_s, full.time_s[:n])
    assert np.array_equal(log.joint_position, full.joint_position[:n].reshape(log.joint_position.shape))
    assert np.array_equal(log.joint_effort, full.joint_effort[:n].reshape(log.joint_effort.shape))
    for name, values in log.pressure_pa.items():
        assert np.array_equal(values, full.pressure_pa[name][:len(values)])
    assert log.events == full.events[:len(log.events)]
    assert all(full.metadata[name] == record for name, record in log.metadata.items())


def flip_offsets(data: bytes, seed: int) -> list[tuple[int, int]]:
    """(offset, xor mask) to damage: each record's opcode, length (off by one and wholly) and
    body (first, middle, last byte), the header fields and zstd frame header of the first
    chunks, the magics, and random bytes."""
    flips = [(k, 0xFF) for k in range(len(MAGIC))] + [(len(data) - 1 - k, 0xFF) for k in range(len(MAGIC))]
    chunks = 0
    for offset, opcode, length in records(data):
        body = offset + 9
        flips += [(offset, 0xFF), (offset + 1, 0x01), (offset + 1, 0xFF), (offset + 4, 0xFF), (offset + 8, 0xFF)]
        flips += [(body, 0xFF), (body + length // 2, 0x10), (body + length - 1, 0xFF)] if length else []
        if opcode == CHUNK and chunks < 2:  # times, sizes, CRC, compression, then the zstd frame header
            chunks += 1
            flips += [(k, 0x04) for k in range(body, min(body + 64, body + length))]
    rng = random.Random(seed)
    flips += [(rng.randrange(len(data)), 1 << rng.randrange(8)) for _ in range(60)]
    return sorted(set(flips))


def test_every_flipped_byte_of_a_closed_log_is_an_error(small_logs, tmp_path):
    # a closed log carries CRCs over its chunks, its data section and its summary: no byte of it
    # can change unnoticed (the torn-tail reading is only for files that were not closed)
    _, closed, _, _ = small_logs
    path = tmp_path / "flipped.mcap"
    flips = flip_offsets(closed, seed=1)
    assert len(flips) > 500
    for offset, mask in flips:
        data = bytearray(closed)
        data[offset] ^= mask
        kind, result = read(path, bytes(data))
        assert kind == "error", f"byte {offset} ^ {mask:#x} went unnoticed"


def test_flipped_bytes_of_a_log_that_was_not_closed_are_an_error_or_its_reading(small_logs, tmp_path):
    _, _, unclosed, full = small_logs
    path = tmp_path / "flipped.mcap"
    seen = set()
    rng = random.Random(2)
    offsets = sorted({rng.randrange(len(unclosed)) for _ in range(200)} | set(range(0, 64)))
    for offset in offsets:
        data = bytearray(unclosed)
        data[offset] ^= 0xFF
        kind, result = read(path, bytes(data))
        seen.add(kind)
        if kind == "read":  # a file that was not closed has no CRC over its metadata and framing
            assert not result.complete
    assert seen == {"error", "read"}


def test_a_log_cut_anywhere_reads_as_not_closed_or_is_an_error(small_logs, tmp_path):
    _, closed, unclosed, full = small_logs
    path = tmp_path / "cut.mcap"
    header_end = len(MAGIC) + 9 + struct.unpack_from("<Q", closed, len(MAGIC) + 1)[0]
    footer_start = len(closed) - FOOTER_AND_MAGIC
    boundaries = [offset for offset, _, _ in records(closed)]
    rng = random.Random(3)
    cuts = set(range(0, header_end + 2)) | set(range(footer_start - 2, len(closed)))
    cuts |= {b + d for b in boundaries for d in (-1, 0, 1)} | {rng.randrange(len(closed)) for _ in range(60)}
    samples = set()
    for cut in sorted(cuts):
        kind, result = read(path, closed[:cut])
        if cut < header_end or footer_start + 29 <= cut < len(closed):
            # nothing whole after the magic, or a footer with no magic after it: damage
            assert kind == "error", cut
        else:  # every whole record up to the cut, as from a process killed there
            assert kind == "read", f"cut at {cut}: {result}"
            assert_a_prefix_of(result, full)
            samples.add(len(result.time_s))
    assert len(samples) > 5 and max(samples) == len(full.time_s)
    for cut in range(len(MAGIC), len(unclosed) + 1, 997):  # the file as a killed process left it, cut again
        kind, result = read(path, unclosed[:cut])
        assert kind == ("error" if cut < header_end else "read"), cut
        if kind == "read":
            assert_a_prefix_of(result, full)


def test_a_tail_of_zeros_reads_as_not_closed(small_logs, tmp_path):
    # a file system that crashed can leave the end of a file as zeros
    _, closed, _, full = small_logs
    offset = records(closed)[20][0]
    kind, log = read(tmp_path / "zeros.mcap", closed[:offset] + bytes(5000))
    assert kind == "read"
    assert_a_prefix_of(log, full)
    assert len(log.time_s) > 0


@pytest.mark.parametrize("data, message", [
    (b"", "not an MCAP file: it is empty"),
    (MAGIC[:5], "cut off after 5 bytes, inside the 8 bytes of the MCAP magic"),
    (MAGIC, "holds no whole record after the MCAP magic"),
    (MAGIC + MAGIC, "holds no whole record after the MCAP magic"),
])
def test_a_log_with_nothing_in_it_says_so(tmp_path, data, message):
    kind, error = read(tmp_path / "empty.mcap", data)
    assert kind == "error" and message in str(error)


def test_damage_is_named_and_located(small_logs, tmp_path):
    _, closed, _, _ = small_logs
    path = tmp_path / "damaged.mcap"
    metadata_value = closed.index(b"log_test")  # the scenario name in the softsim record
    chunk = next(offset for offset, opcode, _ in records(closed) if opcode == CHUNK)
    summary = records(closed)[-3][0]  # a summary offset record
    cases = [
        (metadata_value, "data section (all bytes before it) fails its CRC"),
        (chunk + 9 + 200, f"the chunk record at byte {chunk} does not read"),
        (summary + 12, "fails the footer's CRC"),
        (len(closed) - 3, "does not end with the MCAP magic"),
        (len(MAGIC), f"byte {len(MAGIC)} starts a record of unknown opcode"),
    ]
    for offset, message in cases:
        data = bytearray(closed)
        data[offset] ^= 0x20
        kind, error = read(path, bytes(data))
        assert kind == "error" and "damaged trial log" in str(error) and message in str(error), (offset, str(error))

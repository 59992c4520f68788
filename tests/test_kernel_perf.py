"""``bench/kernel_perf.py``: the batch kernel's samples attributed to its compiled functions."""
from __future__ import annotations

import shutil
import struct
import subprocess

import pytest

from bench import kernel_perf


def _fake_elf(body: bytes, n_sections: int) -> bytes:
    """An ELF header whose section headers (64 bytes each) start right after ``body``."""
    head = bytearray(b"\x7fELF" + bytes(60))
    shoff = len(head) + len(body)
    struct.pack_into("<Q", head, 0x28, shoff)
    struct.pack_into("<HH", head, 0x3A, 64, n_sections)
    return bytes(head) + body + bytes(64 * n_sections)


def test_the_object_is_cut_out_of_the_cache_file_at_its_section_headers_end():
    obj = _fake_elf(b"code" * 10, 3)
    assert kernel_perf.elf_in(b"pickled header" + obj + b"the rest of the pickle") == obj
    with pytest.raises(ValueError, match="no ELF"):
        kernel_perf.elf_in(b"no object here")


def test_symbols_are_shortened_to_module_and_function():
    assert kernel_perf.short_name("_ZN8sim_core7physics6kernel16eval_block_stageB4v467B52c8tJTIeF") \
        == "kernel.eval_block_stage"
    assert kernel_perf.short_name("_ZN8sim_core7physics4gear11_struts3_atB3v51B52") == "gear._struts3_at"
    assert kernel_perf.short_name("_ZN7cpython8sim_core7physics6kernel12_batch_blockB4v391") \
        == "(wrapper) kernel._batch_block"
    assert kernel_perf.short_name("NRT_incref") == "NRT_incref"


def test_an_address_belongs_to_the_span_that_holds_it():
    spans = [(100, 200, "a", 1), (200, 260, "b", 2), (300, 310, "a", 3)]   # "a" twice: two copies
    got = [kernel_perf.owner(ip, spans) for ip in (99, 100, 199, 200, 259, 260, 305, 310)]
    assert [None if g is None else g[3] for g in got] == [None, 1, 1, 2, 2, None, 3, None]


def test_fp_widths_counts_each_vector_width_apart():
    """Packed doubles on zmm (AVX-512) and on ymm counted apart, scalar doubles too; moves,
    integer and single-precision instructions not at all (the first version counted ymm only, so
    an AVX-512 processor's vectorised loops showed 0 packed)."""
    seg = [(0, "vfmadd231pd", "%zmm1,%zmm2,%zmm3"),
           (6, "vmulpd", "0x40(%rax),%zmm4,%zmm5"),
           (12, "vaddpd", "%ymm0,%ymm1,%ymm2"),
           (16, "vmulpd", "%xmm0,%xmm1,%xmm2"),        # 2 lanes: neither zmm nor ymm
           (20, "vmulsd", "%xmm0,%xmm1,%xmm2"),
           (24, "vfmadd213sd", "(%rdx),%xmm3,%xmm4"),
           (30, "vmovupd", "%zmm0,(%rax)"),             # a packed move is counted as packed
           (36, "vpaddq", "%zmm0,%zmm1,%zmm2"),         # integer: not a double
           (42, "vmulps", "%zmm0,%zmm1,%zmm2"),         # single precision
           (48, "addsd", "%xmm0,%xmm1"),                # SSE, not VEX-encoded
           (52, "mov", "%rax,%rbx")]
    assert kernel_perf.fp_widths(seg) == (3, 1, 2)


def _perf_works() -> bool:
    if not all(shutil.which(t) for t in ("perf", "readelf", "objdump")):
        return False
    try:
        r = subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-o", "/dev/null", "--", "true"],
                           capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def _shares(out: str) -> dict[str, float]:
    """The script's lines "name  share %" (not the windows' "+offset" lines), by name."""
    shares = {}
    for line in out.splitlines():
        parts = line.strip().split()
        if len(parts) >= 3 and parts[-1] == "%" and not parts[0].startswith("+"):
            shares[" ".join(parts[:-2])] = float(parts[-2])
    return shares


@pytest.mark.skipif(not _perf_works(), reason="needs perf (cpu-clock), readelf and objdump")
def test_the_samples_fall_in_the_kernels_compiled_functions(capsys):
    """Sampled for half a second, the block's time is in its compiled stages (RK4's later stages
    most of all) and its bookkeeping, each with its hottest windows of instructions; also where
    the process called a stage on its own first (its own library, whose copy the block's calls
    then run: how the first version of the script missed them in the full test run)."""
    from test_batch_lanes import DIAG_NONE, _block, _states
    _block(_states()[:3], DIAG_NONE)   # kernel.eval_block_stage called alone, as that test does
    import numba
    threads = numba.get_num_threads()
    assert kernel_perf.main(["--seconds", "0.5", "--windows", "2", "--steps", "300"]) == 0
    assert numba.get_num_threads() == threads   # the process's thread count is left as it was
    out = capsys.readouterr().out
    shares = _shares(out)
    assert shares["kernel.eval_block_stage"] > 25.0, out
    assert shares["kernel._run_block"] > 3.0, out
    assert sum(v for k, v in shares.items() if k.startswith("kernel.")) > 70.0, out
    assert "kernel.eval_block_stage: its hottest windows" in out
    assert sum(1 for line in out.splitlines() if line.strip().startswith("+0x")) >= 4, out


@pytest.mark.skipif(not _perf_works(), reason="needs perf (cpu-clock), readelf and objdump")
def test_the_single_aircrafts_samples_fall_in_its_compiled_step(capsys):
    """``--single``: the single aircraft's step, sampled the same way, is in its own compiled
    functions (the struts' forces and the derivative above all), not in the batch's."""
    assert kernel_perf.main(["--single", "--seconds", "0.5", "--windows", "2", "--steps", "2000"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("one aircraft (half_thrust.toml"), out
    shares = _shares(out)
    assert shares["gear._struts3_at"] > 20.0, out
    assert shares["kernel.eval_lane_at"] > 10.0, out
    assert not any(k.startswith("kernel.eval_block") for k in shares), out
    assert sum(v for k, v in shares.items() if k.startswith(("kernel.", "gear."))) > 70.0, out

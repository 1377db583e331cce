"""`tallow bench loops`: the launch costs it reports are measured for every kernel and mode."""

from pipeline.bench.loops import measure


def test_every_kernel_is_timed_inline_and_on_the_pool():
    from solver import runtime

    runtime.init("cpu")
    (row,) = measure(sizes=(100,))
    assert row["particles"] == 100 and row["empty_us"] > 0.0
    for kernel in ("per_particle", "pairs"):
        for mode in ("pool", "inline"):
            assert row[f"{kernel}_{mode}_us"] > 0.0

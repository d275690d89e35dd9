"""Instructions and flops per env-step of the two kernels, counted by `scripts/kernel_counts.py`
(callgrind, Compensation-v0 with randomization="paper"): what the throughput suite's
flop/s and fraction of peak are computed from. Written by `scripts/kernel_counts.py --write`."""

#: Where the counts were taken (`digest`: `scripts/kernel_counts.py`'s `source_digest`).
SOURCE = {"commit": "79a95d6", "digest": "1cea87c6bc65557a", "num_envs": 256, "steps": [20, 60], "machine": "x86_64"}

#: Per env-step, by kernel.
COUNTS = {
    "scalar": {"instructions": 6330.2, "flops_f64": 1709.4, "flops_f32": 0.0, "fp_instructions": 1220.9},
    "simd": {"instructions": 2266.9, "flops_f64": 1574.8, "flops_f32": 0.0, "fp_instructions": 529.6},
}

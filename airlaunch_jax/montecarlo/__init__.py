"""Monte Carlo over dispersions: success probability of an extraction, and what drives failure.

`monte_carlo(scenario, dispersions, n, seed)` runs n extractions, each with its inputs drawn
from `dispersions` and its own gust realisation. Sample i depends on (seed, i) only
(`model/dispersions.py` says how), so the per-sample results do not depend on the chunk size or
the number of devices.

The work goes in chunks. Each chunk is split evenly over every local device, and each
device runs the same jitted single-device program (`jit(vmap)` over blocks of samples) on
its slice, all at once: the same code on one CPU, one GPU or eight. (Not an SPMD program
partitioned by XLA: that one is fused differently and changes last bits, so a sample's
result would depend on the device count.) Several hosts: start every process with
`jax.distributed.initialize` (the CLI's --coordinator, --num-processes, --process-id);
process p computes chunks c with c % count == p, on its own local devices, into one
output folder on a file system that all hosts share; there is no communication between
them beyond the folder. With an output folder,
each finished chunk is written into NumPy columns in place (`table/<column>.npy`, one file
per column: NumPy's own format, columnar, readable without this package and without a new
dependency) and then committed by atomically replacing the process's progress file; a run
killed at any moment loses at most the chunk in flight, and `resume=True` finishes it with
the same table as an uninterrupted run. The host holds one chunk at a time, and the report's
statistics are streamed from the table in blocks (`summarise`), so the memory does not
grow with n.

Success is `SuccessCriteria.success`: ignition found, the run finite, ignition pitch in the
window, |pitch rate| at ignition under a limit, the minimum ceiling clearance above a
margin and the separation at ignition above a minimum. A sample that goes non-finite or
never reaches ignition is kept, flagged and counted as a failure.

Where things are: `criteria` (success, the smooth margin), `program` (one sample, the compiled
block program, block and chunk sizes), `result` (`MonteCarloResult`), `store` (the folder:
manifest, columns, resume, several hosts), `stats` and `intervals` (bounded-memory summaries,
Wilson intervals), `run` (`monte_carlo`), `drivers` (`failure_drivers`), `report` (markdown and
figures).
"""
from .criteria import MonteCarloError, SuccessCriteria
from .drivers import failure_drivers, spearman
from .intervals import wilson_interval
from .program import (BATCH_AXIS, TURBULENCE_SALT, accelerator_block_size, batch_options, default_block_size,
                      default_chunk_size, run_sample, sample_inputs, sample_key)
from .report import report_markdown, write_report
from .result import MonteCarloResult
from .run import monte_carlo
from .stats import RunSummary, streamed_quantiles, summarise
from .store import FIGURE_SAMPLES, load_head, load_result

__all__ = ["MonteCarloError", "SuccessCriteria", "failure_drivers", "spearman", "wilson_interval", "BATCH_AXIS",
           "TURBULENCE_SALT", "accelerator_block_size", "batch_options", "default_block_size",
           "default_chunk_size", "run_sample", "sample_inputs", "sample_key", "report_markdown", "write_report",
           "MonteCarloResult", "monte_carlo", "RunSummary", "streamed_quantiles", "summarise", "FIGURE_SAMPLES",
           "load_head", "load_result"]

"""`hybridgen bench` (make bench): timings of the generated C, against LAPACK, Eigen and
Pinocchio, its flop floor, and from Python. A program, not a test: nothing here asserts a time.
It lives apart from the library (top-level ``bench/``, installed as ``hybridgen.bench``); the
library does not import it, only the CLI's ``bench`` command does, on demand.

For every bundled arm and synthetic DH arms of 2 to 12 joints: codegen and compile time,
code size, and a C++ harness (bench/templates/harness.cpp.jinja) that reports the median and
99th percentile ns per call of the generated functions, of LAPACK ``dgeev`` and Eigen's
fixed-size ``EigenSolver`` on the same matrices, and of Pinocchio's Jacobian and hybrid step
on a model built from the same DH table (checked against ours first), plus this CPU's scalar
peak; the flops and libm calls of each function, counted exactly (count_operations). From
Python (Panda): the numpy reference, CasADi's own ``Function`` call and ``map``, one ctypes
call per configuration, and the batch entry point. Every ratio is taken from numbers
measured in the same run.

The controller and sampled-data rows (bench/templates/control.cpp.jinja, no Pinocchio needed;
alone: ``hybridgen bench --only control``): ``hybrid_step`` with DAMPED on cost cases above and
below the damping threshold beside MIN_NORM, ``controller_step`` with its remedies off and on
beside ``hybrid_step``, ``poles_sampled`` per call and the Panda's ``poles_sampled_batch`` sweep
of 10^5 configurations.

Modules: ``driver`` (the run, arm by arm), ``harness`` (the C++ harness: build, run, codegen
times), ``control`` (the controller and sampled-data harness), ``pinocchio`` (Pinocchio's C++
API and the same arm as its model), ``counting`` (exact operation counts), ``python_timing``
(timings from Python), ``report`` (markdown and figure).
"""


class BenchError(RuntimeError):
    """A tool or library the benchmark needs is missing, or a harness failed its own checks."""

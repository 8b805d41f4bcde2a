"""Build hook for the optional compiled kernel loops (everything else: pyproject.toml).

``pip install -e .`` (what ``make`` runs) compiles cgdsl/kernel/subdivision/cc_kernels.c
(Catmull-Clark) and cgdsl/kernel/intersection/cc_curves.c (curve/curve intersection) with
the system C compiler. The extensions are optional: if one cannot be built the install
still succeeds and the kernel uses its numpy code, which gives byte-identical results.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "cgdsl.kernel.subdivision.cc_kernels",
            ["cgdsl/kernel/subdivision/cc_kernels.c"],
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        ),
        Extension(
            "cgdsl.kernel.intersection.cc_curves",
            ["cgdsl/kernel/intersection/cc_curves.c"],
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        ),
    ]
)

"""Build hook for the optional compiled Catmull-Clark loops (everything else: pyproject.toml).

``pip install -e .`` (what ``make`` runs) compiles cgdsl/kernel/subdivision/cc_kernels.c
with the system C compiler. The extension is optional: if it cannot be built the install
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
        )
    ]
)

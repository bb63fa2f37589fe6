"""Build the optional C front end that calls kernels from Python (rehabctl.kernels._fastcall).

``optional=True``: where it cannot be built, rehabctl still installs and calls kernels through
ctypes (slower, same results).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "rehabctl.kernels._fastcall",
            sources=["src/rehabctl/kernels/_fastcall.c"],
            optional=True,
        )
    ]
)

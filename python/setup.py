"""Builds trajpred_client with its gRPC stubs generated from the repository's proto/."""
import os
import sys

from setuptools import setup
from setuptools.command.build_py import build_py

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import build_stubs  # noqa: E402


class BuildWithStubs(build_py):
    def run(self):
        super().run()
        build_stubs.generate(os.path.join(self.build_lib, "trajpred_client", "_proto"))


setup(cmdclass={"build_py": BuildWithStubs})

"""The live-server fixtures of tests/harness/server_fixtures.py (server, start_server,
client_binary, ngsim_csv), with tests/harness importable by the test modules."""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "harness"))

from server_fixtures import client_binary, ngsim_csv, server, start_server  # noqa: E402,F401

"""Fixtures of the studies tests."""

import argparse
import sys

import pytest


@pytest.fixture
def study_main():
    """``maglev-ftc study ...`` as the command-line shell runs it: ``studies.cli.register`` on an
    argparse parser, a UsageError or ParameterError printed as one line on stderr with exit code
    2, no traceback. The shell itself (``maglev.cli``) is being rewritten apart from studies/;
    this stands in for its contract so that the study subcommand is tested on its own."""
    from maglev.errors import ParameterError, UsageError
    from studies.cli import register

    class Parser(argparse.ArgumentParser):
        def error(self, message):  # one line instead of usage + message
            raise UsageError(f"{self.prog}: {message}")

    def main(argv):
        parser = Parser(prog="maglev-ftc")
        register(parser.add_subparsers(dest="command", required=True, parser_class=Parser))
        try:
            args = parser.parse_args(argv)
            return int(args.func(args) or 0)
        except (UsageError, ParameterError) as err:
            print(f"maglev-ftc: error: {err}", file=sys.stderr)
            return 2

    return main

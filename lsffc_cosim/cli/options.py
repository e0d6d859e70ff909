"""Options several commands share: ``--out DIR`` / ``--force`` of the commands that write an output folder,
and the types of ``--seed`` and of counts (``--jobs``).

The folder itself is handled by `lsffc_cosim.outdir` (claimed, status marked, bad input leaves nothing); the CLI
entry point wraps a command in it when the command's parser was set up here.
"""
from __future__ import annotations


def _integer(text: str, low: int) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
    return value


def seed(text: str) -> int:
    """argparse type of ``--seed``: an integer >= 0 (numpy's seeds), so the message names the option."""
    return _integer(text, 0)


def count(text: str) -> int:
    """argparse type of a count such as ``--jobs``: an integer >= 1."""
    return _integer(text, 1)


def add_output_arguments(parser, required: bool = True, default: str | None = None,
                         help: str = "output folder (created; must be new, empty, or an earlier result with "
                                     "--force)") -> None:
    parser.add_argument("--out", required=required, default=default, metavar="DIR", help=help)
    parser.add_argument("--force", action="store_true",
                        help="replace an earlier result in --out (it is kept aside until this run has ended, and "
                             "put back if this run stops on bad input)")
    parser.set_defaults(output_folder=True)

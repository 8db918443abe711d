"""The ``spot-bench`` command line: one module per subcommand, over the library.

Errors that are the user's (a bad name, path or value) are printed as one sentence,
without a traceback, and exit with 2 (:class:`spot_framework.errors.ExitCode`); other
failures exit with 1.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import click

from spot_framework._warnings import show_each_warning_once
from spot_framework.cli import catalogue, dataset, evaluate, run, study, tune
from spot_framework.cli.signals import Terminated, interrupt_code, terminate
from spot_framework.errors import ExitCode, SpotError, disk_full, interrupt

__all__ = ["Terminated", "cli", "main"]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="spot-framework", prog_name="spot-framework")
def cli() -> None:
    """Detect and track small, low-contrast moving objects; benchmark the methods.

    Methods are compositions of stage plugins (Spot, frame differencing, MOG2, ...);
    `spot-bench list` shows what is installed.
    """


for command in (
    catalogue.version,
    catalogue.list_command,
    run.run,
    run.report,
    dataset.dataset,
    evaluate.evaluate,
    tune.tune,
    tune.tune_table_command,
    study.study,
):
    cli.add_command(command)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``spot-bench``: user errors as one line, exit code 2."""
    import faulthandler
    import signal
    import threading
    import warnings

    shown = warnings.showwarning
    show_each_warning_once()
    in_main = threading.current_thread() is threading.main_thread()
    # SIGTERM (timeout, a scheduler) and SIGHUP (the terminal closed) as Ctrl-C is
    handled = [signal.SIGTERM, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])]
    previous = {s: signal.signal(s, terminate) for s in handled} if in_main else {}
    if in_main:  # Ctrl-C as UserInterrupt: a KeyboardInterrupt a stage raises is not one
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, interrupt)
    # a crash nothing can catch (a segfault in a C extension) says where it happened
    faults = not faulthandler.is_enabled()
    if faults:
        faulthandler.enable()
    try:
        _main(argv)
    finally:  # a caller in the same process gets its own way of showing warnings back
        if faults:
            faulthandler.disable()
        warnings.showwarning = shown
        for number, handler in previous.items():
            signal.signal(number, handler)


def _main(argv: Sequence[str] | None) -> None:
    try:
        cli.main(args=list(argv) if argv is not None else None, standalone_mode=False)
    except click.exceptions.Abort as error:
        # click turns a KeyboardInterrupt (Ctrl-C, or SIGTERM as Terminated) into Abort
        cause = error.__cause__ or error.__context__
        if isinstance(cause, KeyboardInterrupt):
            click.echo("terminated" if isinstance(cause, Terminated) else "interrupted", err=True)
            sys.exit(interrupt_code(cause))
        click.echo("aborted", err=True)
        sys.exit(ExitCode.INTERRUPTED)
    except click.ClickException as error:
        error.show()
        sys.exit(error.exit_code)
    except SpotError as error:
        click.echo(f"error: {error}", err=True)
        sys.exit(error.exit_code)
    except KeyboardInterrupt as error:
        click.echo("interrupted", err=True)
        sys.exit(interrupt_code(error))
    except Exception as error:  # a bug, or bad input no check caught: one line, exit 1
        if isinstance(error, OSError) and disk_full(error):  # tune, study: they resume
            where = f" writing {error.filename}" if error.filename else ""
            click.echo(
                f"error: the disk is full ({error.strerror}{where}): what "
                "was written before stays; free some space and give the same command again "
                "to resume",
                err=True,
            )
            sys.exit(ExitCode.FAILED)
        import os

        if os.environ.get("SPOT_FRAMEWORK_TRACEBACK"):
            raise
        where = ""
        trace = error.__traceback__
        while trace is not None and trace.tb_next is not None:
            trace = trace.tb_next
        if trace is not None:
            where = f" (at {trace.tb_frame.f_code.co_filename}:{trace.tb_lineno})"
        click.echo(
            f"error: {type(error).__name__}: {error}{where}\n"
            "this is not a usage error; set SPOT_FRAMEWORK_TRACEBACK=1 for the traceback",
            err=True,
        )
        sys.exit(ExitCode.FAILED)

"""Log tools: info, recover, export, plot, replay, resim, bench.

Each module has `add_parser(subparsers)` (registers its subcommand and sets `func=run`),
`run(args) -> int` and `main(argv) -> int`; `python -m sitl.log.tools.<name>` runs it alone.
"""

TOOLS = ("info", "recover", "export", "plot", "replay", "resim", "bench")

"""The `orchard` command line: the user's front door to every service.

`main` builds the parser and maps failures to exit statuses; each command group has its module
(`world`, `fleet`, `map`, `plan`, `replay`) with `add_parsers(subparsers)` and handlers
`handler(args, console) -> int`; `argtypes` checks argument values, `errors` names the two kinds
of failure, `display` owns what the terminal shows.
"""

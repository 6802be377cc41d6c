"""Subcommands contributed by analysis (entry-point group quadsym.commands)."""


def register_lyapunov(sub):
    sub.add_parser("lyapunov", help="numerical checks of the Lyapunov arguments (in progress)")


def register_linearize(sub):
    sub.add_parser("linearize", help="linearized stability reports (in progress)")

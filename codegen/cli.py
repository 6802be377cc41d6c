"""Subcommands contributed by codegen (entry-point group quadsym.commands)."""


def register_export_c(sub):
    sub.add_parser("export-c", help="export the controller as embedded C (in progress)")


def register_sil(sub):
    sub.add_parser("sil", help="software in the loop with the compiled C controller (in progress)")

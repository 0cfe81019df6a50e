"""The command line of the stack, above the plumbing (issue 23: each command a module with add_arguments and run)."""

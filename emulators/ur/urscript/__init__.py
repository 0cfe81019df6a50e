"""The URScript subset the emulated controller runs: a parser (``lark``) and an interpreter of threads in
control ticks. :func:`compile_script` is the controller's compile step, :class:`Interpreter` a running program."""

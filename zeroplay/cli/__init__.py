"""The command line: ``main`` parses and dispatches; each command is one module here
(``play``, ``selfplay``, ``arena``, ``analyze``, ``eval``, ``report``, ``pg``, ``bench``,
``serve``); ``configdoc`` writes docs/CONFIG.md. The Python face is ``zeroplay.api``.
"""

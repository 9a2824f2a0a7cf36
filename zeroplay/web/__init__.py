"""``zeroplay serve``: play, analyse and watch training in the browser.

``engine`` holds what the pages ask of the project (positions, analyses, solver scores, run
folders) in plain Python; ``app`` is the Starlette application around it; ``static/`` the
page itself (no build step, no CDN). Needs the ``web`` extra: ``pip install -e '.[web]'``.
"""

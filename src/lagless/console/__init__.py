"""The operator console: a person drives a scenario from the browser (``lagless console``).

:mod:`lagless.console.person` puts a person's input device in the simulated operator's
place; :mod:`lagless.console.page` is the page (viser); :mod:`lagless.console.app` runs a
scenario at wall-clock pace with both.
"""

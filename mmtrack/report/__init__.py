"""Stage 4, run → what users take away: command and error tables, the error report, CSV /
JSON writers and plots."""

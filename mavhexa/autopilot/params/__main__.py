"""Print the parameter table of docs/mavlink.md."""

from mavhexa.autopilot.params.doc import markdown_table

print(markdown_table(), end="")

"""A griffe extension for the API page: a docstring's list that follows its heading line directly
(``**Arguments:**`` then ``- ``x````) gets the blank line Markdown needs to render it as a list."""

import griffe


def separate_lists(text: str) -> str:
    """``text`` with a blank line before every list that directly follows a line of text."""
    out, previous_is_item = [], False
    for line in text.split("\n"):
        is_item = line.lstrip().startswith("- ")
        continuation = previous_is_item and line.startswith(" ") and line.strip()
        if is_item and out and out[-1].strip() and not previous_is_item:
            out.append("")
        out.append(line)
        previous_is_item = is_item or bool(continuation)
    return "\n".join(out)


class SeparateLists(griffe.Extension):
    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = separate_lists(obj.docstring.value)

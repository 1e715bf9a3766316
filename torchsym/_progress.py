"""Progress bars: one home for how torchsym shows long work."""

from __future__ import annotations


def progress_bar(iterable=None, *, progress: bool, **kwargs):
    """A tqdm bar (``tqdm.auto``: a widget in notebooks) when ``progress``, else a silent one.

    The silent bar is plain tqdm's: importing ``tqdm.auto`` in a notebook without ipywidgets
    warns, which a call with ``progress=False`` has no reason to do.
    """
    if progress:
        from tqdm.auto import tqdm  # noqa: PLC0415 - tqdm.auto picks the notebook widget
    else:
        from tqdm import tqdm  # noqa: PLC0415
    return tqdm(iterable, disable=not progress, **kwargs)

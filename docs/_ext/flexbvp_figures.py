"""A sphinx-gallery image scraper for the figures flexbvp's plots package returns.

flexbvp draws every figure on a canvas of its own and never through pyplot (flexbvp.plots), so
sphinx-gallery's matplotlib scraper, which asks pyplot for its open figures, does not see them.
This scraper saves every such figure that a block of an example leaves in the example's
namespace, once, before the pyplot figures of the same block (conf.py runs it first: a pyplot
figure that the matplotlib scraper has closed has lost its manager and would look like ours).
"""

from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

_SHOWN = "_shown_in_gallery"


def _own_canvas_figures(namespace):
    for value in list(namespace.values()):
        candidates = value if isinstance(value, list | tuple) else [value]
        for item in candidates:
            # a figure pyplot manages has a manager, and the matplotlib scraper saves it
            if isinstance(item, Figure) and item.canvas.manager is None:
                yield item


def scrape(block, block_vars, gallery_conf):
    """Save the new flexbvp figures of this block; the reST that shows them."""
    paths = []
    for figure in _own_canvas_figures(block_vars["example_globals"]):
        if getattr(figure, _SHOWN, False):
            continue
        path = next(block_vars["image_path_iterator"])
        # tight: what is drawn beyond the figure's box (a legend below the axes) is not cut off
        figure.savefig(path, dpi=100, bbox_inches="tight")
        setattr(figure, _SHOWN, True)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])

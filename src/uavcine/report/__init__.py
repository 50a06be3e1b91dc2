"""Layer 5, what people read. :mod:`uavcine.report.kit` is the HTML/PNG kit every page is built
from (page skeleton, CSS, escaping, tables, images as data URIs, PNG encoders); the pages are
:mod:`~uavcine.report.evaluation` (its figures in :mod:`~uavcine.report.evaluation_figures`),
:mod:`~uavcine.report.sweep` and :mod:`~uavcine.report.plan`; :mod:`~uavcine.report.tables` prints
the terminal tables. Imports the layers below; nothing below imports it."""

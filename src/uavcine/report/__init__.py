"""Layer 5, what people read. :mod:`uavcine.report.kit` is the HTML/PNG kit every page is built
from (page skeleton, CSS, escaping, tables, images as data URIs, PNG encoders, links relative to a
page) and :mod:`~uavcine.report.palette` the one colour table (one colour per shot type, the
verdicts', the policies'); the pages are :mod:`~uavcine.report.evaluation` (its figures in
:mod:`~uavcine.report.evaluation_figures`, its sample clips in :mod:`~uavcine.report.samples`),
:mod:`~uavcine.report.sweep`, :mod:`~uavcine.report.plan`, :mod:`~uavcine.report.replay` (its
shot-type shares in :mod:`~uavcine.report.replay_shots`) and :mod:`~uavcine.report.governor_page`;
:mod:`~uavcine.report.governed` words what a governor did for the pages and the terminal, and
:mod:`~uavcine.report.tables` prints the terminal tables. Imports the layers below; nothing below
imports it."""

"""Layer 5, what people read: the HTML/PNG kit and the evaluation, sweep and plan pages, and the
terminal tables. Imports the layers below; nothing below imports it."""

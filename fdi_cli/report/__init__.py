"""Report writing: PNG plots, Markdown, self-contained HTML and result.json."""

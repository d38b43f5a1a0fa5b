"""Reports: tables (Markdown, CSV, LaTeX), figures and summaries built from the library's results.

This layer formats and writes; the numbers come from the numerical modules.
"""

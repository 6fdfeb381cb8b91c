"""A run's report: what it says (report_contents.py), its figures and files (report.py), its page
(report_page.py) and the figures' decimation (decimate.py)."""

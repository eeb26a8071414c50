"""What a person reads after a trial: plots, the HTML report, before/after images, video."""

from cabclean.report.html import REPORT_FILE, VIDEO_FILE, rebuild_report, write_report
from cabclean.report.video import VideoWriter, write_video

__all__ = [
    "REPORT_FILE",
    "VIDEO_FILE",
    "VideoWriter",
    "rebuild_report",
    "write_report",
    "write_video",
]

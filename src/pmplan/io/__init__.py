"""Files: TOML reading, trajectory CSVs, result directories written atomically.

The bottom layer beside ``pmplan.motion``: it knows file formats, not the model.
"""

from pmplan.io.csvfile import read_csv, read_trajectory, write_csv
from pmplan.io.files import check_file_name, read_text
from pmplan.io.output import OutputExistsError, atomic_output_dir, check_output_dir, write_json
from pmplan.io.provenance import provenance, write_summary
from pmplan.io.toml import read_toml

__all__ = [
    "OutputExistsError",
    "atomic_output_dir",
    "check_file_name",
    "check_output_dir",
    "provenance",
    "read_csv",
    "read_text",
    "read_toml",
    "read_trajectory",
    "write_csv",
    "write_json",
    "write_summary",
]

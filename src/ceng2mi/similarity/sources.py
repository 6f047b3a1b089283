"""A submission's C/C++ sources, read as data: from a folder, a .zip or a tar, never unpacked
onto disk and never run.

Only regular files with a C/C++ extension are read. Skipped, each with a one-line reason: links
(never followed), devices and FIFOs, paths that leave the submission (absolute, ``..``), files
over ``MAX_FILE_BYTES`` (no one writes a 1 MB source file by hand), binary files (a NUL byte)
and files that are not UTF-8. A submission with nothing left to compare says why.
"""

import os
import stat
import tarfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from .vendored import library_of

ARCHIVE_SUFFIXES = (".zip", ".tar.gz", ".tgz", ".tar.bz2", ".tar.xz", ".tar")
SOURCE_SUFFIXES = (".c", ".cc", ".cpp", ".cxx", ".c++", ".h", ".hh", ".hpp", ".hxx", ".h++",
                   ".inl", ".ipp", ".tpp")
MAX_FILE_BYTES = 1 << 20
MAX_MEMBERS = 10_000  # entries looked at in one submission, as grade's unpacking allows
MAX_SOURCE_BYTES = 32 << 20  # read from one submission in all


def student_name(entry):
    """The entry's name without its archive extension: hw1_e1234567.tar.gz -> hw1_e1234567."""
    name = Path(entry).name
    for suffix in ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


@dataclass(frozen=True)
class SourceFile:
    path: str  # relative to the submission, with /
    text: str


@dataclass
class Submission:
    name: str
    files: list = field(default_factory=list)     # [SourceFile] compared
    vendored: list = field(default_factory=list)  # [(library, path)] set aside
    skipped: list = field(default_factory=list)   # [(path, reason)]
    reason: str = ""  # why nothing of it is compared, where nothing is

    @property
    def lines(self):
        return sum(f.text.count("\n") + 1 for f in self.files)


def read_submission(entry, name=None):
    """The Submission in the folder or archive ``entry`` (its name: ``name`` or the entry's)."""
    entry = Path(entry)
    sub = Submission(name or student_name(entry))
    reader = _Reader(sub)
    try:
        if entry.is_symlink():
            raise _Refused(f"{entry.name}: a link, not followed")
        if entry.is_dir():
            _read_folder(entry, reader)
        elif entry.name.lower().endswith(".zip"):
            _read_zip(entry, reader)
        elif entry.name.lower().endswith(ARCHIVE_SUFFIXES):
            _read_tar(entry, reader)
        else:
            raise _Refused(f"{entry.name}: not a folder, .zip or tar")
    except _Refused as e:
        sub.reason = str(e)
    sub.files.sort(key=lambda f: f.path)
    if not sub.reason and not sub.files:
        sub.reason = ("empty: no files at all" if not reader.seen else
                      "no C or C++ source files to compare" +
                      (" (only third-party libraries)" if sub.vendored else ""))
    return sub


class _Refused(Exception):
    pass


class _Reader:
    """Decides, file by file, what is compared, set aside or skipped."""

    def __init__(self, sub):
        self.sub, self.seen, self.total = sub, 0, 0

    def count(self):
        self.seen += 1
        if self.seen > MAX_MEMBERS:
            raise _Refused(f"more than {MAX_MEMBERS} files: not read further")

    def wants(self, path, size=None):
        """Whether ``path`` (declared ``size``, if known) is a source file to read."""
        self.count()
        library = library_of(path)
        if library:  # by where it sits: not read at all (Eigen/Dense has no extension)
            self.sub.vendored.append((library, path))
            return False
        if not path.lower().endswith(SOURCE_SUFFIXES):
            return False
        if size is not None and size > MAX_FILE_BYTES:
            self.skip(path, f"{size} bytes, more than the {MAX_FILE_BYTES} a source file may have")
            return False
        return True

    def skip(self, path, reason):
        self.sub.skipped.append((path, reason))

    def add(self, path, stream):
        data = stream.read(MAX_FILE_BYTES + 1)  # what it holds, whatever it declared
        if len(data) > MAX_FILE_BYTES:
            return self.skip(path, f"more than the {MAX_FILE_BYTES} bytes a source file may have")
        self.total += len(data)
        if self.total > MAX_SOURCE_BYTES:
            raise _Refused(f"more than {MAX_SOURCE_BYTES} bytes of sources: not read further")
        if b"\0" in data:
            return self.skip(path, "binary (a NUL byte), not source code")
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            return self.skip(path, f"not UTF-8 (byte {e.start})")
        library = library_of(path, text)
        if library:
            self.sub.vendored.append((library, path))
        else:
            self.sub.files.append(SourceFile(path, text))


def inside(name):
    """``name`` as a relative path with /, or None where it leaves the submission."""
    text = name.replace("\\", "/")
    pure = PurePosixPath(text)
    if pure.is_absolute() or (len(text) > 1 and text[1] == ":") or "\0" in text \
            or ".." in pure.parts:
        return None
    parts = [p for p in pure.parts if p not in ("", ".")]
    return "/".join(parts) or None


def _read_folder(root, reader):
    for folder, dirs, files in os.walk(root):  # never descends into links to folders
        dirs.sort()
        for name in sorted(dirs) + sorted(files):
            path = Path(folder) / name
            relative = path.relative_to(root).as_posix()
            mode = path.lstat().st_mode
            if stat.S_ISLNK(mode):
                reader.count()
                reader.skip(relative, "a link, not followed")
            elif stat.S_ISREG(mode):
                if reader.wants(relative, path.lstat().st_size):
                    try:
                        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
                    except OSError as e:
                        reader.skip(relative, f"cannot be read ({e.strerror or e})")
                        continue
                    with os.fdopen(fd, "rb") as f:
                        reader.add(relative, f)
            elif not stat.S_ISDIR(mode):
                reader.count()
                reader.skip(relative, "a device, FIFO or socket, not a file")


def _read_zip(source, reader):
    try:
        with zipfile.ZipFile(source) as archive:
            for info in archive.infolist():
                kind = stat.S_IFMT(info.external_attr >> 16)
                path = inside(info.filename)
                if info.is_dir():
                    continue
                if path is None:
                    reader.count()
                    reader.skip(info.filename, "a path outside the submission, not followed")
                elif kind == stat.S_IFLNK:
                    reader.count()
                    reader.skip(path, "a link, not followed")
                elif kind not in (0, stat.S_IFREG):
                    reader.count()
                    reader.skip(path, "a device, FIFO or socket, not a file")
                elif reader.wants(path, info.file_size):
                    with archive.open(info) as member:
                        reader.add(path, member)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError,
            OSError) as e:
        raise _Refused(f"{source.name}: a damaged or unreadable zip ({e})") from None


def _read_tar(source, reader):
    try:
        with tarfile.open(source, "r:*") as archive:
            for member in archive:  # streamed: a header bomb stops at MAX_MEMBERS
                path = inside(member.name)
                if member.isdir():
                    continue
                if path is None:
                    reader.count()
                    reader.skip(member.name, "a path outside the submission, not followed")
                elif member.issym() or member.islnk():
                    reader.count()
                    reader.skip(path, "a link, not followed")
                elif not member.isreg():
                    reader.count()
                    reader.skip(path, "a device, FIFO or socket, not a file")
                elif reader.wants(path, member.size):
                    reader.add(path, archive.extractfile(member))
    except (tarfile.TarError, zlib.error, EOFError, OSError) as e:
        raise _Refused(f"{source.name}: a damaged or unreadable tar ({e})") from None

"""Unpack one submission into its scratch folder, and read what it wrote back, safely.

A submission is a folder (copied), a ``.zip`` or a tar (``.tar``, ``.tar.gz``/``.tgz``,
``.tar.bz2``, ``.tar.xz``). Refused, with a one-line reason: a member whose path leaves the
folder (absolute, ``..``), links (symbolic or hard), device files, FIFOs and sockets, and
anything that unpacks past ``max_bytes`` or ``max_files``, counted as the bytes actually written
(an archive's declared sizes can lie: zip bombs do).
"""

import os
import stat
import tarfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath

CHUNK = 1 << 20
MAKEFILES = ("GNUmakefile", "makefile", "Makefile")
JUNK = ("__MACOSX",)  # what macOS's zip adds beside the real folder


class SubmissionError(ValueError):
    """A submission that cannot be graded as it is; ``reason`` is one line."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


def unpack_submission(source, dest, *, max_bytes, max_files):
    """Unpack ``source`` into the empty (or new) folder ``dest``; return the folder to build
    in: ``dest``, or its one subfolder when the archive wraps everything in one (as most do)."""
    source, dest = Path(source), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    if any(dest.iterdir()):
        raise ValueError(f"{dest} is not empty")
    writer = _Writer(dest, max_bytes, max_files)
    name = source.name.lower()
    if source.is_symlink():
        raise SubmissionError(f"{source.name}: a link, not a folder or an archive")
    if source.is_dir():
        _copy_folder(source, writer)
    elif name.endswith(".zip"):
        _unzip(source, writer)
    elif name.endswith((".tar", ".tar.gz", ".tgz", ".tar.bz2", ".tar.xz")):
        _untar(source, writer)
    elif name.endswith(".rar"):
        raise SubmissionError(f"{source.name}: RAR archives are not supported "
                              "(unpack it into a folder and grade the folder)")
    else:
        raise SubmissionError(f"{source.name}: not a folder, .zip, .tar or .tar.gz")
    return _build_folder(dest)


def read_output(root, relative, *, max_bytes):
    """The bytes of ``root/relative`` when it is a regular file of at most ``max_bytes``
    reached through no link (each component opened with O_NOFOLLOW), else SubmissionError."""
    parts = PurePosixPath(relative).parts
    if not parts or PurePosixPath(relative).is_absolute() or ".." in parts:
        raise SubmissionError(f"{relative}: not a path inside the run folder")
    fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY)
    try:
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            flags = os.O_RDONLY | os.O_NOFOLLOW | (os.O_NONBLOCK if last else os.O_DIRECTORY)
            try:
                child = os.open(part, flags, dir_fd=fd)
            except OSError as e:
                kind = "a link" if _is_link(part, fd) else (e.strerror or str(e))
                raise SubmissionError(f"{relative}: refused ({kind})") from None
            os.close(fd)
            fd = child
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise SubmissionError(f"{relative}: refused (not a regular file)")
        if info.st_size > max_bytes:
            raise SubmissionError(f"{relative}: {info.st_size} bytes, more than the "
                                  f"{max_bytes} bytes an output may have")
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read(max_bytes + 1)
        if len(data) > max_bytes:
            raise SubmissionError(f"{relative}: more than the {max_bytes} bytes an output may have")
        return data
    finally:
        os.close(fd)


def _is_link(name, dir_fd):
    try:
        return stat.S_ISLNK(os.lstat(name, dir_fd=dir_fd).st_mode)
    except OSError:
        return False


class _Writer:
    """Creates the submission's files under ``root``, counting files and bytes written."""

    def __init__(self, root, max_bytes, max_files):
        self.root = root.resolve()
        self.max_bytes, self.max_files = max_bytes, max_files
        self.bytes = self.files = 0

    def path(self, name):
        """The destination of an archive member, refusing names that leave the folder."""
        text = name.replace("\\", "/")  # Windows zips use either separator
        pure = PurePosixPath(text)
        if pure.is_absolute() or (len(text) > 1 and text[1] == ":") or "\0" in text:
            raise SubmissionError(f"{name}: an absolute path")
        if ".." in pure.parts:
            raise SubmissionError(f"{name}: a path that leaves the submission's folder (..)")
        parts = [p for p in pure.parts if p not in ("", ".")]
        if not parts:
            return None  # the archive's own "./"
        return self.root.joinpath(*parts)

    def count(self):
        self.files += 1
        if self.files > self.max_files:
            raise SubmissionError(f"more than {self.max_files} files and folders")

    def folder(self, path):
        if path is None or path.is_dir():
            return
        self.count()
        try:
            path.mkdir(parents=True)
        except OSError as e:
            raise SubmissionError(f"{path.relative_to(self.root)}: cannot be created "
                                  f"({e.strerror or e})") from None

    def file(self, path, source, executable=False):
        """Copy the open binary stream ``source`` into the new file ``path``."""
        if path is None:
            raise SubmissionError("a file without a name")
        self.count()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW,
                         0o755 if executable else 0o644)
        except FileExistsError:
            raise SubmissionError(f"{path.relative_to(self.root)}: appears twice") from None
        except OSError as e:
            raise SubmissionError(f"{path.relative_to(self.root)}: cannot be created "
                                  f"({e.strerror or e})") from None
        with os.fdopen(fd, "wb") as out:
            while chunk := source.read(CHUNK):
                self.bytes += len(chunk)
                if self.bytes > self.max_bytes:
                    raise SubmissionError(f"unpacks to more than {self.max_bytes} bytes")
                out.write(chunk)


def _copy_folder(source, writer):
    for folder, dirs, files in os.walk(source):  # os.walk never follows links to folders
        for name in sorted(dirs) + sorted(files):
            src = Path(folder) / name
            relative = src.relative_to(source)
            mode = src.lstat().st_mode
            dest = writer.root / relative
            if stat.S_ISLNK(mode):
                raise SubmissionError(f"{relative}: a link (links are not accepted)")
            if stat.S_ISDIR(mode):
                writer.folder(dest)
            elif stat.S_ISREG(mode):
                fd = os.open(src, os.O_RDONLY | os.O_NOFOLLOW)
                with os.fdopen(fd, "rb") as f:
                    writer.file(dest, f, executable=bool(mode & 0o111))
            else:
                raise SubmissionError(f"{relative}: a device, FIFO or socket, not a file")


def _unzip(source, writer):
    try:
        with zipfile.ZipFile(source) as archive:
            for info in archive.infolist():
                mode = info.external_attr >> 16  # the Unix mode, where a Unix zip stored one
                kind = stat.S_IFMT(mode)
                if kind == stat.S_IFLNK:
                    raise SubmissionError(f"{info.filename}: a link (links are not accepted)")
                if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
                    raise SubmissionError(f"{info.filename}: a device, FIFO or socket, not a file")
                path = writer.path(info.filename)
                if info.is_dir():
                    writer.folder(path)
                else:
                    with archive.open(info) as member:
                        writer.file(path, member, executable=bool(mode & 0o111))
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as e:
        raise SubmissionError(f"{source.name}: a damaged or unreadable zip ({e})") from None


def _untar(source, writer):
    try:
        with tarfile.open(source, "r:*") as archive:
            for member in archive:  # streamed: a header bomb stops at max_files
                if member.issym() or member.islnk():
                    raise SubmissionError(f"{member.name}: a link (links are not accepted)")
                if not (member.isdir() or member.isreg()):
                    raise SubmissionError(f"{member.name}: a device, FIFO or socket, not a file")
                path = writer.path(member.name)
                if member.isdir():
                    writer.folder(path)
                else:
                    writer.file(path, archive.extractfile(member),
                                executable=bool(member.mode & 0o111))
    except (tarfile.TarError, zlib.error, EOFError, OSError) as e:
        raise SubmissionError(f"{source.name}: a damaged or unreadable tar ({e})") from None


def _build_folder(dest):
    """``dest``, or the one folder in it that holds everything (``hw1_e1234567/Makefile``)."""
    if any((dest / name).is_file() for name in MAKEFILES):
        return dest
    entries = [p for p in dest.iterdir() if p.name not in JUNK]
    if len(entries) == 1 and entries[0].is_dir():
        return entries[0]
    return dest

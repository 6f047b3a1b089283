"""grade.unpack: submissions unpacked safely (real zips and tars made here, hostile ones
included) and outputs read back only as regular files."""

import io
import os
import stat
import tarfile
import zipfile

import pytest

from ceng2mi.grade.unpack import SubmissionError, read_output, unpack_submission

MiB = 1 << 20
LIMITS = {"max_bytes": 10 * MiB, "max_files": 50}
MAKEFILE = b"Raytracer: main.cpp\n\tg++ -O3 -o Raytracer main.cpp\n"
MAIN = b"int main() { return 0; }\n"


def make_zip(path, members):
    """members: (name, bytes) for files, (name, None) for folders."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members:
            if data is None:
                archive.writestr(zipfile.ZipInfo(name.rstrip("/") + "/"), b"")
            else:
                archive.writestr(name, data)
    return path


def make_tar(path, members, mode="w:gz"):
    """members: tarfile.TarInfo with the data (None for anything but files)."""
    with tarfile.open(path, mode) as archive:
        for info, data in members:
            if data is not None:
                info.size = len(data)
            archive.addfile(info, io.BytesIO(data) if data is not None else None)
    return path


def tar_file(name, data, mode=0o644):
    info = tarfile.TarInfo(name)
    info.mode = mode
    return info, data


def tar_entry(name, kind, linkname=""):
    info = tarfile.TarInfo(name)
    info.type, info.linkname = kind, linkname
    return info, None


def refused(source, dest, **limits):
    with pytest.raises(SubmissionError) as caught:
        unpack_submission(source, dest, **(limits or LIMITS))
    assert "\n" not in caught.value.reason
    return caught.value.reason


def test_a_zip_wrapped_in_one_folder_unpacks_to_that_folder(tmp_path):
    source = make_zip(tmp_path / "hw1_e1234567.zip",
                      [("hw1_e1234567/", None), ("hw1_e1234567/Makefile", MAKEFILE),
                       ("hw1_e1234567/src/main.cpp", MAIN), ("__MACOSX/._Makefile", b"junk")])
    folder = unpack_submission(source, tmp_path / "out", **LIMITS)
    assert folder == tmp_path / "out" / "hw1_e1234567"
    assert (folder / "Makefile").read_bytes() == MAKEFILE
    assert (folder / "src" / "main.cpp").read_bytes() == MAIN


@pytest.mark.parametrize("mode, suffix", [("w:gz", ".tar.gz"), ("w:gz", ".tgz"), ("w", ".tar")])
def test_a_tar_unpacks_with_its_executable_bits(tmp_path, mode, suffix):
    source = make_tar(tmp_path / f"hw1{suffix}",
                      [tar_file("Makefile", MAKEFILE), tar_file("run.sh", b"#!/bin/sh\n", 0o4755),
                       tar_file("./src/main.cpp", MAIN)], mode)
    folder = unpack_submission(source, tmp_path / "out", **LIMITS)
    assert folder == tmp_path / "out"
    assert (folder / "src" / "main.cpp").read_bytes() == MAIN
    assert stat.S_IMODE((folder / "run.sh").stat().st_mode) == 0o755  # no setuid
    assert stat.S_IMODE((folder / "Makefile").stat().st_mode) == 0o644


def test_a_folder_is_copied_and_refused_with_a_link_or_a_fifo_in_it(tmp_path):
    source = tmp_path / "hw1"
    (source / "src").mkdir(parents=True)
    (source / "Makefile").write_bytes(MAKEFILE)
    (source / "src" / "main.cpp").write_bytes(MAIN)
    folder = unpack_submission(source, tmp_path / "out", **LIMITS)
    assert (folder / "src" / "main.cpp").read_bytes() == MAIN
    (source / "src" / "secrets").symlink_to("/etc/passwd")
    assert refused(source, tmp_path / "out2") == "src/secrets: a link (links are not accepted)"
    (source / "src" / "secrets").unlink()
    (source / "src" / "lib").symlink_to("/usr/lib", target_is_directory=True)
    assert refused(source, tmp_path / "out3") == "src/lib: a link (links are not accepted)"
    (source / "src" / "lib").unlink()
    os.mkfifo(source / "pipe")
    assert refused(source, tmp_path / "out4") == "pipe: a device, FIFO or socket, not a file"


@pytest.mark.parametrize("name", ["../evil.sh", "src/../../evil.sh", "/tmp/evil.sh",
                                  "..\\evil.sh", "C:/evil.sh"])
def test_paths_that_leave_the_folder_are_refused(tmp_path, name):
    outside = tmp_path / "evil.sh"
    for kind, source in (("zip", make_zip(tmp_path / "a.zip", [("Makefile", MAKEFILE),
                                                                (name, b"rm -rf ~\n")])),
                         ("tar", make_tar(tmp_path / "a.tar.gz", [tar_file("Makefile", MAKEFILE),
                                                                  tar_file(name, b"rm\n")]))):
        reason = refused(source, tmp_path / f"out-{kind}")
        assert reason.startswith(name) and ("absolute" in reason or "leaves" in reason), reason
        assert not outside.exists() and not os.path.exists("/tmp/evil.sh")


@pytest.mark.parametrize("kind, what", [(tarfile.SYMTYPE, "a link"), (tarfile.LNKTYPE, "a link"),
                                        (tarfile.CHRTYPE, "a device"),
                                        (tarfile.BLKTYPE, "a device"),
                                        (tarfile.FIFOTYPE, "a device")])
def test_tar_links_and_devices_are_refused(tmp_path, kind, what):
    source = make_tar(tmp_path / "a.tgz", [tar_file("Makefile", MAKEFILE),
                                           tar_entry("output.ppm", kind, "/etc/shadow")])
    assert refused(source, tmp_path / "out").startswith(f"output.ppm: {what}")


def test_a_zip_symlink_member_is_refused(tmp_path):
    source = tmp_path / "a.zip"
    with zipfile.ZipFile(source, "w") as archive:
        link = zipfile.ZipInfo("output.ppm")
        link.external_attr = (stat.S_IFLNK | 0o777) << 16  # how Info-ZIP stores a link
        archive.writestr(link, "/etc/shadow")
    assert refused(source, tmp_path / "out") == "output.ppm: a link (links are not accepted)"
    assert not (tmp_path / "out" / "output.ppm").exists()


def test_a_zip_bomb_stops_at_the_size_limit_whatever_its_header_says(tmp_path):
    source = make_zip(tmp_path / "bomb.zip", [("Makefile", MAKEFILE),
                                              ("zeros.bin", bytes(200 * MiB))])
    assert source.stat().st_size < 1 * MiB
    assert refused(source, tmp_path / "out") == f"unpacks to more than {10 * MiB} bytes"
    assert sum(f.stat().st_size for f in (tmp_path / "out").rglob("*")) <= 10 * MiB
    # The same bomb with the sizes in its headers rewritten to 1 KiB: refused all the same.
    liar = tmp_path / "liar.zip"
    data = bytearray(source.read_bytes())
    real = (200 * MiB).to_bytes(4, "little")
    assert data.count(real) == 2  # the local header and the central directory
    data = data.replace(real, (1024).to_bytes(4, "little"))
    liar.write_bytes(bytes(data))
    reason = refused(liar, tmp_path / "out-liar")
    assert "damaged" in reason or "more than" in reason, reason
    assert sum(f.stat().st_size for f in (tmp_path / "out-liar").rglob("*")) <= 10 * MiB


def test_a_tar_bomb_stops_at_the_size_and_the_file_count_limits(tmp_path):
    big = make_tar(tmp_path / "big.tar.gz", [tar_file("zeros.bin", bytes(50 * MiB))])
    assert refused(big, tmp_path / "out") == f"unpacks to more than {10 * MiB} bytes"
    many = make_tar(tmp_path / "many.tar.gz", [tar_file(f"f{i}.txt", b"x") for i in range(51)])
    assert refused(many, tmp_path / "out2") == "more than 50 files and folders"


def test_other_kinds_and_damaged_archives_are_refused(tmp_path):
    rar = tmp_path / "hw1.rar"
    rar.write_bytes(b"Rar!\x1a\x07\x00")
    assert "RAR archives are not supported" in refused(rar, tmp_path / "o1")
    doc = tmp_path / "hw1.docx"
    doc.write_bytes(b"PK")
    assert refused(doc, tmp_path / "o2") == "hw1.docx: not a folder, .zip, .tar or .tar.gz"
    broken = tmp_path / "hw1.zip"
    broken.write_bytes(b"PK\x03\x04 not really a zip")
    assert refused(broken, tmp_path / "o3").startswith("hw1.zip: a damaged or unreadable zip")
    twice = make_tar(tmp_path / "twice.tar", [tar_file("a.cpp", MAIN), tar_file("a.cpp", MAIN)],
                     "w")
    assert refused(twice, tmp_path / "o4") == "a.cpp: appears twice"


def test_read_output_reads_regular_files_only(tmp_path):
    run = tmp_path / "run"
    (run / "sub").mkdir(parents=True)
    (run / "output.ppm").write_bytes(b"P3\n1 1\n255\n0 0 0\n")
    (run / "sub" / "img.ppm").write_bytes(b"P6")
    assert read_output(run, "output.ppm", max_bytes=100) == b"P3\n1 1\n255\n0 0 0\n"
    assert read_output(run, "sub/img.ppm", max_bytes=100) == b"P6"
    secret = tmp_path / "expected.ppm"
    secret.write_bytes(b"SECRET")
    (run / "link.ppm").symlink_to(secret)
    (run / "linked").symlink_to(tmp_path, target_is_directory=True)
    os.mkfifo(run / "fifo.ppm")
    cases = {"link.ppm": "link.ppm: refused (a link)",
             "linked/expected.ppm": "linked/expected.ppm: refused (a link)",
             "fifo.ppm": "fifo.ppm: refused (not a regular file)",
             "output.ppm": "output.ppm: 17 bytes, more than the 10 bytes an output may have",
             "../expected.ppm": "../expected.ppm: not a path inside the run folder",
             "sub": "sub: refused (not a regular file)"}
    for name, reason in cases.items():
        with pytest.raises(SubmissionError) as caught:
            read_output(run, name, max_bytes=10 if name == "output.ppm" else 100)
        assert caught.value.reason == reason

"""A dataset folder's layout: object names, where each file goes, the folder a dataset may be written into."""

from __future__ import annotations

import pytest

from graspscan.errors import OutputError
from graspscan.io.dataset import (
    check_dataset_folder, contacts_key, contacts_path, object_names, objects_path, part_key, part_path, safe_name,
    staging_folder, staging_key,
)
from graspscan.io.dataset_store import write_objects


@pytest.mark.parametrize(
    ("stem", "name"),
    [("box", "box"), ("my part=2", "my_part_2"), (".hidden", "hidden"), ("_x", "x"), ("a/b", "a_b"), ("é", "object"), ("caf\u00e9", "caf_"),
     ("", "object"), ("...", "object"), ("x" * 300, "x" * 100)],
)
def test_names_keep_only_hive_safe_characters_and_never_start_hidden(stem, name):
    assert safe_name(stem) == name


def test_names_are_made_unique_without_regard_to_case_or_to_taken_suffixes():
    sources = ["a/box.stl", "b/box.obj", "c/Box.ply", "box-2.stl", "torus.stl"]
    assert object_names(sources) == ["box", "box-3", "Box-4", "box-2", "torus"]
    assert len({name.lower() for name in object_names(sources)}) == len(sources)


def test_paths_keep_grasp_rows_alone_under_the_star_star_glob(tmp_path):
    """``*/*.parquet`` matches the parts only: contacts are a level deeper, the table a level higher."""
    assert part_path(tmp_path, "box").relative_to(tmp_path).as_posix() == "object=box/part-00000.parquet"
    assert contacts_path(tmp_path, "box").relative_to(tmp_path).as_posix() == "_contacts/object=box/contacts.parquet"
    assert staging_folder(tmp_path, "box").relative_to(tmp_path).as_posix() == "_staging/object=box"
    assert objects_path(tmp_path).relative_to(tmp_path).as_posix() == "_objects.parquet"
    assert (part_key("box"), contacts_key("box"), staging_key("box")) == (
        "object=box/part-00000.parquet", "_contacts/object=box/contacts.parquet", "_staging/object=box")


def test_a_dataset_folder_is_made_but_never_over_a_file(tmp_path):
    assert check_dataset_folder(tmp_path / "grasps").is_dir()
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        check_dataset_folder(tmp_path / "file")
    with pytest.raises(OutputError, match="does not exist"):
        check_dataset_folder(tmp_path / "no" / "grasps")


def test_a_folder_of_other_files_is_refused_but_a_dataset_folder_is_reused(tmp_path):
    root = check_dataset_folder(tmp_path / "grasps")
    write_objects(root, [{"name": "box", "status": "done"}])
    (root / "object=box").mkdir()
    (root / "_staging").mkdir()
    assert check_dataset_folder(root) == root
    (root / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="'notes.txt', which is no part of a graspscan dataset"):
        check_dataset_folder(root)


def test_a_parts_contacts_are_found_under_contacts_and_staged_parts_keep_the_single_file_rule(tmp_path):
    """Every reader finds a part's contacts where the dataset run commits them; writers staging a part do not."""
    from graspscan.io.paths import contacts_path_for, grasps_path_for

    assert contacts_path_for(part_path(tmp_path, "box")) == contacts_path(tmp_path, "box")
    assert grasps_path_for(contacts_path(tmp_path, "box")) == part_path(tmp_path, "box")
    staged = staging_folder(tmp_path, "box") / "part-00000.parquet"
    assert contacts_path_for(staged) == staged.with_name("part-00000.contacts.parquet")
    assert contacts_path_for(tmp_path / "box.parquet") == tmp_path / "box.contacts.parquet"
    assert grasps_path_for(tmp_path / "box.contacts.parquet") == tmp_path / "box.parquet"
    assert contacts_path_for(tmp_path / "object=box" / "best.parquet") == tmp_path / "object=box" / "best.contacts.parquet"
    assert grasps_path_for(tmp_path / "contacts.parquet") is None


def test_no_file_is_written_into_a_partition_where_the_datasets_readers_would_take_it_for_rows(tmp_path):
    """``quality`` on a part would default to ``object=box/part-00000.quality.parquet``: refused, one line."""
    from graspscan.io.paths import check_output_path

    write_objects(tmp_path, [{"name": "box", "status": "done"}])
    part_path(tmp_path, "box").parent.mkdir()
    for name in ("part-00000.quality.parquet", "x.npz"):
        with pytest.raises(OutputError, match="inside the dataset partition"):
            check_output_path(part_path(tmp_path, "box").with_name(name))
    staging_folder(tmp_path, "box").mkdir(parents=True)
    assert check_output_path(staging_folder(tmp_path, "box") / "part-00000.parquet")
    assert check_output_path(tmp_path.parent / "box.quality.parquet")
    (tmp_path / "elsewhere" / "object=box").mkdir(parents=True)  # a folder of that name outside a dataset
    assert check_output_path(tmp_path / "elsewhere" / "object=box" / "best.parquet")


def test_commands_given_the_dataset_folder_or_its_objects_table_name_a_part_to_give(tmp_path):
    from graspscan.io.metadata import read_run_metadata

    write_objects(tmp_path, [{"name": "box", "status": "done"}])
    with pytest.raises(OutputError, match="is a dataset folder, not a file: give one object's part"):
        read_run_metadata(tmp_path)
    with pytest.raises(OutputError, match="is a dataset's objects table, not a grasps file: give one object's part"):
        read_run_metadata(objects_path(tmp_path))
    from graspscan.errors import ContactsError
    from graspscan.io.contacts_file import read_contacts

    with pytest.raises(ContactsError, match="is a dataset folder, not a file: give one object's part"):
        read_contacts(tmp_path)

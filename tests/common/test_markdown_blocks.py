import pytest

from ffsms_drake.common.markdown_blocks import rewrite_blocks, update_files


def test_a_block_is_replaced_and_the_rest_kept():
    text = "a\n<!-- t:x:begin -->\nold\n<!-- t:x:end -->\nb\n"
    assert rewrite_blocks(text, "t", {"x": "new"}) == "a\n<!-- t:x:begin -->\nnew\n<!-- t:x:end -->\nb\n"


def test_a_missing_block_or_part_is_named():
    with pytest.raises(SystemExit, match="docs/x.md has no <!-- t:y:begin -->"):
        rewrite_blocks("nothing", "t", {"y": "1"}, where="docs/x.md")
    with pytest.raises(SystemExit, match="no 'z' part"):
        rewrite_blocks("<!-- t:z:begin --><!-- t:z:end -->", "t", {}, names=["z"])


def test_check_reports_a_stale_file_and_writes_nothing(tmp_path, capsys):
    f = tmp_path / "p.md"
    f.write_text("<!-- t:x:begin -->\nold\n<!-- t:x:end -->\n")
    assert update_files(tmp_path, {"p.md": None}, "t", {"x": "new"}, True, "tool") == 1
    assert "tool: stale: p.md" in capsys.readouterr().err and "old" in f.read_text()
    assert update_files(tmp_path, {"p.md": None}, "t", {"x": "new"}, False, "tool") == 0
    assert update_files(tmp_path, {"p.md": None}, "t", {"x": "new"}, True, "tool") == 0

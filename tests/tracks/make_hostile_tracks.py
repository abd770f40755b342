"""Write the hostile and broken track files of ``tests/tracks/hostile/`` (committed; small).

    python tests/tracks/make_hostile_tracks.py

Each is a valid little TORCS track (a 100 m x R50 stadium) but for one attack or fault, and
each must be refused by the importer in one ``error:`` line that names the file and what is
wrong, without reading or printing any file outside the track's folder and TORCS's data folder.
``FILES`` maps each file to its text and a fragment of that line (tests/tracks/test_hostile_tracks.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).parent / "hostile"

STADIUM = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params [
{entities}
]>
<params name="hostile">
  <section name="Header"><attstr name="name" val="{name}"/></section>
  <section name="Main Track">
    <attnum name="width" unit="m" val="{width}"/>
    <section name="segments">
      <section name="s1"><attstr name="type" val="str"/><attnum name="lg" unit="m" val="100"/></section>
      <section name="t1"><attstr name="type" val="lft"/><attnum name="radius" unit="m" val="50"/><attnum name="arc" unit="deg" val="180"/></section>
      <section name="s2"><attstr name="type" val="str"/><attnum name="lg" unit="m" val="100"/></section>
      <section name="t2"><attstr name="type" val="lft"/><attnum name="radius" unit="m" val="50"/><attnum name="arc" unit="deg" val="180"/></section>
    </section>
  </section>
  {body}
</params>
"""


def stadium(entities: str = "", name: str = "Stadium", width: str = "10", body: str = "") -> str:
    """The stadium with these DOCTYPE declarations, name, width and extra content."""
    return STADIUM.format(entities=entities, name=name, width=width, body=body)


LAUGHS = '<!ENTITY lol0 "lol">\n' + "\n".join(
    f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10)
)
WIDE_LAUGHS = '<!ENTITY w0 "lol">\n' + "\n".join(
    f'<!ENTITY w{i} "{f"&w{i - 1};" * 100}">' for i in range(1, 4)
)
DEEP = '<!ENTITY d0 "x">\n' + "\n".join(f'<!ENTITY d{i} "&d{i - 1};">' for i in range(1, 7))
BLOWUP = '<!ENTITY k "' + "x" * 1000 + '">\n<!ENTITY h "' + "&k;" * 100 + '">'

#: file name -> (its text, a fragment of the one-line refusal, or a tuple of alternatives)
FILES: dict[str, tuple[str, str | tuple[str, ...]]] = {
    "xxe_passwd_name.xml": (
        stadium('<!ENTITY x SYSTEM "/etc/passwd">', body='<section name="Notes">&x;</section>'),
        "entity &x; ('/etc/passwd'): an absolute path",
    ),
    "xxe_passwd_width.xml": (
        stadium('<!ENTITY w SYSTEM "file:///etc/passwd">', width="&w;"),
        "entity &w; ('file:///etc/passwd'): only relative file paths are read",
    ),
    "dotdot_passwd.xml": (
        stadium(
            '<!ENTITY x SYSTEM "../../../../../../../../../../etc/passwd">',
            body='<section name="Notes">&x;</section>',
        ),
        "resolves outside the track's folder and TORCS's data folder",
    ),
    "dotdot_xml.xml": (
        stadium('<!ENTITY x SYSTEM "../../outside.xml">', body='<section name="N">&x;</section>'),
        "resolves outside the track's folder and TORCS's data folder",
    ),
    "url_entity.xml": (
        stadium('<!ENTITY x SYSTEM "http://127.0.0.1:9/x.xml">', body="<section>&x;</section>"),
        "only relative file paths are read",
    ),
    "not_xml_entity.xml": (
        stadium('<!ENTITY x SYSTEM "make_hostile_tracks.py">', body="<section>&x;</section>"),
        "only .xml files are read",
    ),
    "billion_laughs.xml": (stadium(LAUGHS, name="&lol9;"), "nests 5 deep"),
    "wide_laughs.xml": (
        stadium(WIDE_LAUGHS, name="&w3;"),
        "entity &w3; expands to 3000000 characters",
    ),
    # refused by expat's own amplification limit (expat >= 2.4) or else by the document cap
    "quadratic_blowup.xml": (
        stadium(BLOWUP, body="<section>" + "&h;" * 200 + "</section>"),
        ("input amplification", "the document expands past"),
    ),
    "deep_entities.xml": (stadium(DEEP, name="&d6;"), "nests 5 deep"),
    "parameter_entity.xml": (stadium('<!ENTITY % p "x">'), "parameter entity %p; refused"),
    "undeclared_entity.xml": (stadium(name="&nope;"), "undefined entity"),
    "malformed.xml": (stadium()[:400], "not valid XML"),
    "infinite_width.xml": (stadium(width="1e999"), "width must be a finite number"),
    "no_segments.xml": (
        stadium().replace('name="segments"', 'name="elsewhere"'),
        'Main Track has no <section name="segments">',
    ),
    "open_loop.xml": (
        stadium().replace(
            'val="180"/></section>\n    </section>', 'val="170"/></section>\n    </section>'
        ),
        "track does not close",
    ),
}


def main() -> None:
    """(Re)write every file of FILES into tests/tracks/hostile/."""
    HERE.mkdir(exist_ok=True)
    for name, (text, _) in FILES.items():
        (HERE / name).write_text(text, encoding="utf-8")
    print(f"wrote {len(FILES)} files to {HERE}", file=sys.stderr)


if __name__ == "__main__":
    main()

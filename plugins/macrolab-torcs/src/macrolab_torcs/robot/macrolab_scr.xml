<?xml version="1.0" encoding="UTF-8"?>
<!-- macrolab_scr: the SCR-protocol lockstep robot of macrolab-torcs (GPL-2.0-or-later). -->
<!DOCTYPE params SYSTEM "../../libs/tgf/params.dtd">
<params name="macrolab_scr" type="robotdef">
  <section name="Robots">
    <section name="index">
      <section name="0">
        <attstr name="name" val="macrolab_scr"/>
        <attstr name="desc" val="SCR protocol over UDP in strict lockstep"/>
        <attstr name="team" val="macrolab"/>
        <attstr name="author" val="macrolab"/>
        <attstr name="car name" val="car1-trb1"/>
        <attnum name="race number" val="1"/>
        <attnum name="red" val="1.0"/>
        <attnum name="green" val="0.5"/>
        <attnum name="blue" val="0.0"/>
      </section>
    </section>
  </section>
</params>

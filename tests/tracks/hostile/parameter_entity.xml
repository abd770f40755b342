<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params [
<!ENTITY % p "x">
]>
<params name="hostile">
  <section name="Header"><attstr name="name" val="Stadium"/></section>
  <section name="Main Track">
    <attnum name="width" unit="m" val="10"/>
    <section name="segments">
      <section name="s1"><attstr name="type" val="str"/><attnum name="lg" unit="m" val="100"/></section>
      <section name="t1"><attstr name="type" val="lft"/><attnum name="radius" unit="m" val="50"/><attnum name="arc" unit="deg" val="180"/></section>
      <section name="s2"><attstr name="type" val="str"/><attnum name="lg" unit="m" val="100"/></section>
      <section name="t2"><attstr name="type" val="lft"/><attnum name="radius" unit="m" val="50"/><attnum name="arc" unit="deg" val="180"/></section>
    </section>
  </section>
  
</params>

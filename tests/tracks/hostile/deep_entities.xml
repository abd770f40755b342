<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params [
<!ENTITY d0 "x">
<!ENTITY d1 "&d0;">
<!ENTITY d2 "&d1;">
<!ENTITY d3 "&d2;">
<!ENTITY d4 "&d3;">
<!ENTITY d5 "&d4;">
<!ENTITY d6 "&d5;">
]>
<params name="hostile">
  <section name="Header"><attstr name="name" val="&d6;"/></section>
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

<?xml version="1.0" encoding="UTF-8"?>
<!-- Sample WITSML 1.4.1.1 trajectory (model/examples; docs/case-format.md): the J-well of
     j-well-survey-ft.csv in metres and degrees. tvd, dispNs, dispEw, dls by wellpathpy. -->
<trajectorys xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1">
  <trajectory uidWell="W-1" uidWellbore="WB-1" uid="TRAJ-1">
    <nameWell>Sample J-well</nameWell>
    <nameWellbore>Sample J-well main bore</nameWellbore>
    <name>Definitive survey</name>
    <mdMn uom="m">0</mdMn>
    <mdMx uom="m">2743.200</mdMx>
    <aziRef>true north</aziRef>
    <trajectoryStation uid="ST-01">
      <typeTrajStation>tie in point</typeTrajStation>
      <md uom="m" datum="KB">0.000</md>
      <tvd uom="m" datum="KB">0.000</tvd>
      <incl uom="dega">0.00</incl>
      <azi uom="dega">0.00</azi>
      <dispNs uom="m">0.000</dispNs>
      <dispEw uom="m">0.000</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-02">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">152.400</md>
      <tvd uom="m" datum="KB">152.400</tvd>
      <incl uom="dega">0.00</incl>
      <azi uom="dega">0.00</azi>
      <dispNs uom="m">0.000</dispNs>
      <dispEw uom="m">0.000</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-03">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">304.800</md>
      <tvd uom="m" datum="KB">304.800</tvd>
      <incl uom="dega">0.00</incl>
      <azi uom="dega">0.00</azi>
      <dispNs uom="m">0.000</dispNs>
      <dispEw uom="m">0.000</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-04">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">457.200</md>
      <tvd uom="m" datum="KB">457.200</tvd>
      <incl uom="dega">0.00</incl>
      <azi uom="dega">0.00</azi>
      <dispNs uom="m">0.000</dispNs>
      <dispEw uom="m">0.000</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-05">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">487.680</md>
      <tvd uom="m" datum="KB">487.666</tvd>
      <incl uom="dega">3.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-0.564</dispNs>
      <dispEw uom="m">0.564</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-06">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">518.160</md>
      <tvd uom="m" datum="KB">518.049</tvd>
      <incl uom="dega">6.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-2.255</dispNs>
      <dispEw uom="m">2.255</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-07">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">548.640</md>
      <tvd uom="m" datum="KB">548.264</tvd>
      <incl uom="dega">9.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-5.068</dispNs>
      <dispEw uom="m">5.068</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-08">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">579.120</md>
      <tvd uom="m" datum="KB">578.231</tvd>
      <incl uom="dega">12.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-8.995</dispNs>
      <dispEw uom="m">8.995</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-09">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">609.600</md>
      <tvd uom="m" datum="KB">607.865</tvd>
      <incl uom="dega">15.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-14.026</dispNs>
      <dispEw uom="m">14.026</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-10">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">640.080</md>
      <tvd uom="m" datum="KB">637.087</tvd>
      <incl uom="dega">18.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-20.146</dispNs>
      <dispEw uom="m">20.146</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-11">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">670.560</md>
      <tvd uom="m" datum="KB">665.815</tvd>
      <incl uom="dega">21.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-27.340</dispNs>
      <dispEw uom="m">27.340</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-12">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">701.040</md>
      <tvd uom="m" datum="KB">693.972</tvd>
      <incl uom="dega">24.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-35.587</dispNs>
      <dispEw uom="m">35.587</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-13">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">731.520</md>
      <tvd uom="m" datum="KB">721.479</tvd>
      <incl uom="dega">27.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-44.864</dispNs>
      <dispEw uom="m">44.864</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-14">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">762.000</md>
      <tvd uom="m" datum="KB">748.263</tvd>
      <incl uom="dega">30.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-55.147</dispNs>
      <dispEw uom="m">55.147</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-15">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">792.480</md>
      <tvd uom="m" datum="KB">774.248</tvd>
      <incl uom="dega">33.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-66.407</dispNs>
      <dispEw uom="m">66.407</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-16">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">822.960</md>
      <tvd uom="m" datum="KB">799.365</tvd>
      <incl uom="dega">36.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-78.613</dispNs>
      <dispEw uom="m">78.613</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-17">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">853.440</md>
      <tvd uom="m" datum="KB">823.543</tvd>
      <incl uom="dega">39.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-91.732</dispNs>
      <dispEw uom="m">91.732</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-18">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">883.920</md>
      <tvd uom="m" datum="KB">846.718</tvd>
      <incl uom="dega">42.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-105.728</dispNs>
      <dispEw uom="m">105.728</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-19">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">914.400</md>
      <tvd uom="m" datum="KB">868.825</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-120.562</dispNs>
      <dispEw uom="m">120.562</dispEw>
      <dls uom="dega/30m">2.953</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-20">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1066.800</md>
      <tvd uom="m" datum="KB">976.588</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-196.762</dispNs>
      <dispEw uom="m">196.762</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-21">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1219.200</md>
      <tvd uom="m" datum="KB">1084.351</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-272.962</dispNs>
      <dispEw uom="m">272.962</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-22">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1371.600</md>
      <tvd uom="m" datum="KB">1192.114</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-349.162</dispNs>
      <dispEw uom="m">349.162</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-23">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1524.000</md>
      <tvd uom="m" datum="KB">1299.877</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-425.362</dispNs>
      <dispEw uom="m">425.362</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-24">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1676.400</md>
      <tvd uom="m" datum="KB">1407.640</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-501.562</dispNs>
      <dispEw uom="m">501.562</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-25">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1828.800</md>
      <tvd uom="m" datum="KB">1515.403</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-577.762</dispNs>
      <dispEw uom="m">577.762</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-26">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">1981.200</md>
      <tvd uom="m" datum="KB">1623.166</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-653.962</dispNs>
      <dispEw uom="m">653.962</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-27">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">2133.600</md>
      <tvd uom="m" datum="KB">1730.929</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-730.162</dispNs>
      <dispEw uom="m">730.162</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-28">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">2286.000</md>
      <tvd uom="m" datum="KB">1838.692</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-806.362</dispNs>
      <dispEw uom="m">806.362</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-29">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">2438.400</md>
      <tvd uom="m" datum="KB">1946.455</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-882.562</dispNs>
      <dispEw uom="m">882.562</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-30">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">2590.800</md>
      <tvd uom="m" datum="KB">2054.218</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-958.762</dispNs>
      <dispEw uom="m">958.762</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
    <trajectoryStation uid="ST-31">
      <typeTrajStation>MWD</typeTrajStation>
      <md uom="m" datum="KB">2743.200</md>
      <tvd uom="m" datum="KB">2161.982</tvd>
      <incl uom="dega">45.00</incl>
      <azi uom="dega">135.00</azi>
      <dispNs uom="m">-1034.962</dispNs>
      <dispEw uom="m">1034.962</dispEw>
      <dls uom="dega/30m">0.000</dls>
    </trajectoryStation>
  </trajectory>
</trajectorys>

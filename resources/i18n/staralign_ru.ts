<?xml version='1.0' encoding='utf-8'?>
<!DOCTYPE TS>
<TS version="2.1" language="ru_RU">
<context>
    <name>BudgetPanel</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="223" />
        <source>Components</source>
        <translation>Составляющие</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="227" />
        <source>star direction sigma, arcsec</source>
        <translation>СКО направления на звезду, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="228" />
        <source>theodolite pointing sigma, arcsec</source>
        <translation>СКО наведения теодолита, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="230" />
        <source>scan points</source>
        <translation>точек скана</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="231" />
        <source>field of view, deg</source>
        <translation>поле зрения, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="232" />
        <source>theodolite measurements in the transfer</source>
        <translation>измерений теодолитами в переходе</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="234" />
        <source>repeats of each reading</source>
        <translation>повторов каждого отсчёта</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="246" />
        <source>result</source>
        <translation>результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="246" />
        <source>sigma xy</source>
        <translation>СКО xy</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="247" />
        <source>sigma z</source>
        <translation>СКО z</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="247" />
        <source>rule</source>
        <translation>правило</translation>
    </message>
</context>
<context>
    <name>DevicesPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="40" />
        <source>device</source>
        <translation>прибор</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="40" />
        <source>state</source>
        <translation>состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="41" />
        <source>last reading</source>
        <translation>последний отсчёт</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="41" />
        <source>warning</source>
        <translation>предупреждение</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="56" />
        <source>Connect all</source>
        <translation>Подключить все</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="57" />
        <source>Connect</source>
        <translation>Подключить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="58" />
        <source>Disconnect</source>
        <translation>Отключить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="59" />
        <source>Inject fault</source>
        <translation>Внести сбой</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="60" />
        <source>Simulated stand only: the selected device fails its next reading</source>
        <translation>Только для имитатора стенда: следующий отсчёт выбранного прибора завершится сбоем</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="88" />
        <source>connected</source>
        <translation>подключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="88" />
        <source>disconnected</source>
        <translation>отключён</translation>
    </message>
</context>
<context>
    <name>ExplorerPanel</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="290" />
        <source>Path and estimate</source>
        <translation>Путь и оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="292" />
        <source>from</source>
        <translation>от</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="294" />
        <source>to</source>
        <translation>до</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="307" />
        <source>Frame graph</source>
        <translation>Граф систем координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="309" />
        <source>3D frames</source>
        <translation>Системы координат в 3D</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="311" />
        <source>Budget what-if</source>
        <translation>Бюджет ошибок: что если</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="323" />
        <source>Frame graph engine: %1</source>
        <translation>Расчёт графа: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="349" />
        <source>Edge %1</source>
        <translation>Ребро %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="350" />
        <location filename="../../app/gui/explorer.py" line="376" />
        <source>sigma (arcsec, %1 axes): </source>
        <translation>СКО (угл. с, в осях %1): </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="353" />
        <source>covariance (rad^2, %1 axes):</source>
        <translation>ковариация (рад^2, в осях %1):</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="355" />
        <source>provenance: </source>
        <translation>происхождение: </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="362" />
        <source>Pick two different frames.</source>
        <translation>Выберите две разные системы координат.</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="366" />
        <source>%1 and %2 are not connected.</source>
        <translation>%1 и %2 не связаны.</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="369" />
        <source>Path: </source>
        <translation>Путь: </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="370" />
        <source>Along the path</source>
        <translation>Вдоль пути</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="371" />
        <source>Fused estimate</source>
        <translation>Совместная оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="382" />
        <source>Loops: none (the measured transitions form a tree).</source>
        <translation>Контуров нет (измеренные переходы образуют дерево).</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="385" />
        <source>Loop </source>
        <translation>Контур </translation>
    </message>
</context>
<context>
    <name>FramesView3D</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="141" />
        <source>3D view of all frames (opens with this tab)</source>
        <translation>Все системы координат в 3D (открывается с этой вкладкой)</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="144" />
        <source>Exaggeration</source>
        <translation>Увеличение</translation>
    </message>
</context>
<context>
    <name>MainWindow</name>
    <message>
        <location filename="../../app/gui/main_window.py" line="60" />
        <source>StarAlign - simulated stand</source>
        <translation>StarAlign - имитатор стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="73" />
        <source>Operator</source>
        <translation>Оператор</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="75" />
        <source>Frame explorer</source>
        <translation>Обзор систем координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="82" />
        <source>Devices</source>
        <translation>Приборы</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="83" />
        <source>Session</source>
        <translation>Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="84" />
        <source>Results</source>
        <translation>Результаты</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="85" />
        <source>Log</source>
        <translation>Журнал</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="109" />
        <source>StarAlign ready on the simulated stand: connect the devices (Devices panel) and press Start scan.</source>
        <translation>StarAlign готов к работе на имитаторе стенда: подключите приборы (панель «Приборы») и нажмите «Начать скан».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="123" />
        <source>&amp;Session</source>
        <translation>&amp;Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="124" />
        <source>Start scan</source>
        <translation>Начать скан</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="126" />
        <source>Pause</source>
        <translation>Пауза</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="127" />
        <source>Resume</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="128" />
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="129" />
        <source>Export observation file...</source>
        <translation>Экспорт файла наблюдений...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="136" />
        <source>Quit</source>
        <translation>Выход</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="140" />
        <source>&amp;Help</source>
        <translation>&amp;Справка</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="141" />
        <source>What is wired to the core</source>
        <translation>Что подключено к ядру</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="147" />
        <source>Engine wiring</source>
        <translation>Подключение к ядру</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="188" />
        <source>connecting...</source>
        <translation>подключение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="188" />
        <source>disconnecting...</source>
        <translation>отключение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="194" />
        <source>%1 connected</source>
        <translation>%1 подключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="194" />
        <source>%1 disconnected</source>
        <translation>%1 отключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="209" />
        <source>simulated fault: no reply from %1 (cable pulled)</source>
        <translation>имитация сбоя: %1 не отвечает (отсоединён кабель)</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="211" />
        <source>fault armed on %1: its next reading fails</source>
        <translation>сбой задан для %1: его следующий отсчёт не удастся</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="314" />
        <source>scan resumed</source>
        <translation>скан продолжен</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="232" />
        <source>starting</source>
        <translation>запуск</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="242" />
        <source>scan started: %1 points</source>
        <translation>скан начат: %1 точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="270" />
        <source>Paused. Press Resume to continue.</source>
        <translation>Пауза. Нажмите «Продолжить».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="271" />
        <source>scan paused</source>
        <translation>скан приостановлен</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="283" />
        <source>abort requested</source>
        <translation>запрошено прерывание</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="287" />
        <source>running</source>
        <translation>выполняется</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="298" />
        <source>step %1 stored (%2): %3</source>
        <translation>шаг %1 сохранён (%2): %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="320" />
        <source>Reading stored: %1. Press Next (F6).</source>
        <translation>Отсчёт сохранён: %1. Нажмите «Далее» (F6).</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="330" />
        <source>Device fault at step %1: %2. The scan is paused; fix the device (reconnect it if needed) and press Resume: it continues from step %1.</source>
        <translation>Сбой прибора на шаге %1: %2. Скан приостановлен; устраните неисправность (при необходимости переподключите прибор) и нажмите «Продолжить»: скан продолжится с шага %1.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="346" />
        <source>Scan complete. Results are in the Results panel; export or report them.</source>
        <translation>Скан завершён. Результаты на панели «Результаты»; их можно экспортировать или оформить отчёт.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="349" />
        <source>scan complete</source>
        <translation>скан завершён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="356" />
        <source>Scan interrupted: %1. The session is kept in the store.</source>
        <translation>Скан прерван: %1. Сеанс сохранён в хранилище.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="358" />
        <source>scan interrupted: %1</source>
        <translation>скан прерван: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="408" />
        <source>Export observation file</source>
        <translation>Экспорт файла наблюдений</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="418" />
        <source>exported %1</source>
        <translation>экспортировано: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="425" />
        <source>Calibration report</source>
        <translation>Протокол калибровки</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="431" />
        <source>report: staralign.app.report is not available yet</source>
        <translation>протокол: модуль staralign.app.report ещё не готов</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="434" />
        <source>report written: %1</source>
        <translation>протокол записан: %1</translation>
    </message>
</context>
<context>
    <name>ResultsPanel</name>
    <message>
        <location filename="../../app/gui/results.py" line="43" />
        <source>No results yet</source>
        <translation>Результатов пока нет</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="45" />
        <location filename="../../app/gui/results.py" line="152" />
        <source>Angles in arcsec</source>
        <translation>Углы в угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="48" />
        <source>Export...</source>
        <translation>Экспорт...</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="49" />
        <source>Report...</source>
        <translation>Протокол...</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="58" />
        <source>transition</source>
        <translation>переход</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="58" />
        <source>angle x</source>
        <translation>угол x</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="58" />
        <source>angle y</source>
        <translation>угол y</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="58" />
        <source>angle z</source>
        <translation>угол z</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="59" />
        <source>sigma dir</source>
        <translation>СКО напр.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="59" />
        <source>sigma roll</source>
        <translation>СКО разв.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="59" />
        <source>from</source>
        <translation>от</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="96" />
        <source>%1 transitions; chi2 = %2 with %3 dof</source>
        <translation>переходов: %1; хи-квадрат = %2 при %3 ст. св.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="100" />
        <source>Not determined yet: %1</source>
        <translation>Пока не определено: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="130" />
        <source>Loop checks: no independent loop among the measured transitions (nothing to close).</source>
        <translation>Проверка контуров: среди измеренных переходов нет независимых контуров (замыкать нечего).</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="142" />
        <source>Loop checks: </source>
        <translation>Проверка контуров: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="152" />
        <source>Angles in DMS</source>
        <translation>Углы в ° ' "</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="167" />
        <source>rotation vector: </source>
        <translation>вектор поворота: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="169" />
        <source>sigma in %1 axes: </source>
        <translation>СКО в осях %1: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="171" />
        <source>direction / roll: </source>
        <translation>направление / разворот: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="172" />
        <source>covariance (rad^2, %1 axes):</source>
        <translation>ковариация (рад^2, в осях %1):</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="173" />
        <source>provenance: </source>
        <translation>происхождение: </translation>
    </message>
</context>
<context>
    <name>ScanPlots</name>
    <message>
        <location filename="../../app/gui/plots.py" line="28" />
        <source>Cross in the field of view (arrows: 1" = %1)</source>
        <extracomment>residual arrows in the field-of-view plot: 1 arcsec is drawn as this many degrees</extracomment>
        <translation>Крест в поле зрения (стрелки: 1" = %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="31" />
        <source>x, deg</source>
        <translation>x, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="32" />
        <source>y, deg</source>
        <translation>y, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="40" />
        <source>sigma of M[cube &lt;- internal] vs points</source>
        <translation>СКО M[куб &lt;- ВСК] от числа точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="42" />
        <location filename="../../app/gui/plots.py" line="51" />
        <source>points taken</source>
        <translation>снято точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="43" />
        <source>sigma, arcsec</source>
        <translation>СКО, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="47" />
        <source>direction</source>
        <translation>направление</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="49" />
        <source>roll</source>
        <translation>разворот</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="50" />
        <source>chi-square</source>
        <translation>хи-квадрат</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="57" />
        <source>dof (expected)</source>
        <translation>ст. св. (ожидаемое)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="108" />
        <source>%1 points: sigma %2"/%3", chi2 %4 / dof %5</source>
        <translation>%1 точек: СКО %2"/%3", хи-квадрат %4 / ст. св. %5</translation>
    </message>
</context>
<context>
    <name>SessionPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="259" />
        <source>Store</source>
        <translation>Хранилище</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="259" />
        <source>Session</source>
        <translation>Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="260" />
        <source>Operation</source>
        <translation>Операция</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="260" />
        <source>Status</source>
        <translation>Состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="261" />
        <source>Observations</source>
        <translation>Наблюдения</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="262" />
        <source>Started</source>
        <translation>Начат</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="262" />
        <source>Engine</source>
        <translation>Расчёт</translation>
    </message>
</context>
<context>
    <name>StandView</name>
    <message>
        <location filename="../../app/gui/view3d.py" line="55" />
        <source>Loading the 3D view...</source>
        <translation>Загрузка 3D-вида...</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="61" />
        <source>Exaggeration</source>
        <translation>Увеличение</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="66" />
        <source>Misalignments are drawn this many times larger; residual vectors another 10 times</source>
        <translation>Рассогласования показаны во столько раз крупнее; векторы невязок ещё в 10 раз</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="86" />
        <source>3D view unavailable: %1</source>
        <translation>3D-вид недоступен: %1</translation>
    </message>
</context>
<context>
    <name>WizardPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="115" />
        <source>Stage I, operation 2a: M[cube &lt;- internal]</source>
        <translation>Этап I, операция 2а: M[куб &lt;- ВСК]</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="118" />
        <source>Connect the devices, then start the scan.</source>
        <translation>Подключите приборы, затем начните скан.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="129" />
        <source>Point at:</source>
        <translation>Наведение на:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="130" />
        <source>Face / circle:</source>
        <translation>Грань / круг:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="131" />
        <source>Repeats:</source>
        <translation>Повторы:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="136" />
        <source>Take reading (F5)</source>
        <translation>Снять отсчёт (F5)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="137" />
        <source>Next (F6)</source>
        <translation>Далее (F6)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="145" />
        <source> points</source>
        <translation> точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="146" />
        <source>Start scan</source>
        <translation>Начать скан</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="147" />
        <source>Pause</source>
        <translation>Пауза</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="148" />
        <source>Resume</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="149" />
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="157" />
        <source>%v / %m points</source>
        <translation>%v / %m точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="181" />
        <source>Step %1 of %2</source>
        <translation>Шаг %1 из %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="184" />
        <source>Mutual sighting: point theodolite %1 at the telescope of %2 and read both circles.</source>
        <translation>Взаимное визирование: наведите теодолит %1 на трубу теодолита %2 и снимите отсчёты по обоим кругам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="187" />
        <source>theodolite %1</source>
        <translation>теодолит %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="190" />
        <source>Autocollimation: with theodolite %1, bring the reflected reticle of face %2 of %3 onto the crosshair and read both circles.</source>
        <translation>Автоколлимация: теодолитом %1 совместите отражённое изображение сетки от грани %2 куба %3 с перекрестием и снимите отсчёты по обоим кругам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="197" />
        <source>Scan point %1: turn the projection theodolite %2 to the node (%3, %4) deg of the cross; read its circles and the star tracker.</source>
        <translation>Точка скана %1: поверните проекционный теодолит %2 на узел (%3, %4) град креста; снимите отсчёты по кругам и показания звёздного датчика.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="201" />
        <source>star tracker %1, node (%2, %3)</source>
        <translation>звёздный датчик %1, узел (%2, %3)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="223" />
        <source>%1 of %2 points done</source>
        <translation>снято %1 из %2 точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="226" />
        <source>%1 of %2 points done, about %3 s left</source>
        <translation>снято %1 из %2 точек, осталось около %3 с</translation>
    </message>
</context>
</TS>
<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE TS>
<TS version="2.1" language="ru_RU">
<context>
    <name>BudgetPanel</name>
    <message>
        <source>Components</source>
        <translation type="vanished">Составляющие</translation>
    </message>
    <message>
        <source>star direction sigma, arcsec</source>
        <translation type="vanished">СКО направления на звезду, угл. с</translation>
    </message>
    <message>
        <source>theodolite pointing sigma, arcsec</source>
        <translation type="vanished">СКО наведения теодолита, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="231"/>
        <source>scan points</source>
        <translation>точек скана</translation>
    </message>
    <message>
        <source>field of view, deg</source>
        <translation type="vanished">поле зрения, град</translation>
    </message>
    <message>
        <source>theodolite measurements in the transfer</source>
        <translation type="vanished">измерений теодолитами в переходе</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="226"/>
        <source>What-if (paper budget)</source>
        <translation>Что если (бюджет ошибок статьи)</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="232"/>
        <source>repeats of each reading</source>
        <translation>повторов каждого отсчёта</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="233"/>
        <source>single theodolite measurement, arcsec</source>
        <translation>одно измерение теодолитом, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="235"/>
        <source>field of view (low-res tracker), deg</source>
        <translation>поле зрения (прибор низкого разрешения), град</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="237"/>
        <source>field of view (high-res tracker), deg</source>
        <translation>поле зрения (прибор высокого разрешения), град</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="239"/>
        <source>resolution (low), arcsec</source>
        <translation>разрешение (низкое), угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="241"/>
        <source>resolution (high), arcsec</source>
        <translation>разрешение (высокое), угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="258"/>
        <source>result</source>
        <translation>результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="258"/>
        <source>sigma xy</source>
        <translation>СКО xy</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="258"/>
        <source>table</source>
        <translation>таблица</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="258"/>
        <source>variant</source>
        <translation>вариант</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="259"/>
        <source>sigma z</source>
        <translation>СКО z</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="259"/>
        <source>paper model xy / z</source>
        <translation>модель статьи xy / z</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="259"/>
        <source>printed</source>
        <translation>в статье</translation>
    </message>
    <message>
        <source>rule</source>
        <translation type="vanished">правило</translation>
    </message>
</context>
<context>
    <name>DevicesPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="79"/>
        <source>device</source>
        <translation>прибор</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="79"/>
        <source>state</source>
        <translation>состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="80"/>
        <source>last reading</source>
        <translation>последний отсчёт</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="80"/>
        <source>warning</source>
        <translation>предупреждение</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="88"/>
        <source>Connect all</source>
        <translation>Подключить все</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="89"/>
        <source>Connect</source>
        <translation>Подключить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="90"/>
        <source>Disconnect</source>
        <translation>Отключить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="91"/>
        <source>Inject fault</source>
        <translation>Внести сбой</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="92"/>
        <source>Simulated stand only: the selected device fails its next reading</source>
        <translation>Только для имитатора стенда: следующий отсчёт выбранного прибора завершится сбоем</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="137"/>
        <location filename="../../app/gui/panels.py" line="146"/>
        <source>connected</source>
        <translation>подключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="137"/>
        <location filename="../../app/gui/panels.py" line="146"/>
        <source>disconnected</source>
        <translation>отключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="147"/>
        <source>FAULT (not responding)</source>
        <translation>СБОЙ (не отвечает)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="148"/>
        <source>connecting...</source>
        <translation>подключение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="149"/>
        <source>disconnecting...</source>
        <translation>отключение...</translation>
    </message>
</context>
<context>
    <name>ExplorerPanel</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="317"/>
        <source>Path and estimate</source>
        <translation>Путь и оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="319"/>
        <source>from</source>
        <translation>от</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="321"/>
        <source>to</source>
        <translation>до</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="334"/>
        <source>Frame graph</source>
        <translation>Граф систем координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="336"/>
        <source>3D frames</source>
        <translation>Системы координат в 3D</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="338"/>
        <source>Budget what-if</source>
        <translation>Бюджет ошибок: что если</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="350"/>
        <source>Frame graph engine: %1</source>
        <translation>Расчёт графа: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="376"/>
        <source>Edge %1</source>
        <translation>Ребро %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="377"/>
        <location filename="../../app/gui/explorer.py" line="403"/>
        <source>sigma (arcsec, %1 axes): </source>
        <translation>СКО (угл. с, в осях %1): </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="380"/>
        <source>covariance (rad^2, %1 axes):</source>
        <translation>ковариация (рад^2, в осях %1):</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="382"/>
        <source>provenance: </source>
        <translation>происхождение: </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="389"/>
        <source>Pick two different frames.</source>
        <translation>Выберите две разные системы координат.</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="393"/>
        <source>%1 and %2 are not connected.</source>
        <translation>%1 и %2 не связаны.</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="396"/>
        <source>Path: </source>
        <translation>Путь: </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="397"/>
        <source>Along the path</source>
        <translation>Вдоль пути</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="398"/>
        <source>Fused estimate</source>
        <translation>Совместная оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="409"/>
        <source>Loops: none (the measured transitions form a tree).</source>
        <translation>Контуров нет (измеренные переходы образуют дерево).</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="412"/>
        <source>Loop </source>
        <translation>Контур </translation>
    </message>
</context>
<context>
    <name>FramesView3D</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="144"/>
        <source>3D view of all frames (opens with this tab)</source>
        <extracomment>the what-if form&apos;s width (px): the budget table gets the rest</extracomment>
        <translation>Все системы координат в 3D (открывается с этой вкладкой)</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="147"/>
        <source>Exaggeration</source>
        <translation>Увеличение</translation>
    </message>
</context>
<context>
    <name>MainWindow</name>
    <message>
        <location filename="../../app/gui/main_window.py" line="134"/>
        <source>StarAlign - simulated stand</source>
        <extracomment>one refresh of labels, log, plots, results and 3D view every REFRESH_MS (5 Hz): all views are repainted together, the 3D view (a native child window, so its GL composition stays inside it) at most once per refresh default dock sizes (a fresh settings file): the Results dock shows this many table rows, the Log dock takes this share of the bottom area&apos;s width (and never less than LOG_MIN_WIDTH px)</extracomment>
        <translation>StarAlign - имитатор стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="143"/>
        <source>Loading the plots...</source>
        <translation>Загрузка графиков...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="150"/>
        <source>Operator</source>
        <translation>Оператор</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="152"/>
        <source>Loading the frame explorer...</source>
        <translation>Загрузка обозревателя систем координат...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="154"/>
        <location filename="../../app/gui/main_window.py" line="307"/>
        <source>Frame explorer</source>
        <translation>Обзор систем координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="161"/>
        <source>Devices</source>
        <translation>Приборы</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="162"/>
        <source>Session</source>
        <translation>Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="163"/>
        <source>Results</source>
        <translation>Результаты</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="165"/>
        <source>Log</source>
        <translation>Журнал</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="193"/>
        <source>Loading the engine and the views...</source>
        <translation>Загрузка расчётного ядра и видов...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="229"/>
        <source>Connect the devices, then start the scan.</source>
        <translation>Подключите приборы, затем начните скан.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="231"/>
        <source>StarAlign ready on the simulated stand: connect the devices (Devices panel) and press Start scan.</source>
        <translation>StarAlign готов к работе на имитаторе стенда: подключите приборы (панель «Приборы») и нажмите «Начать скан».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="280"/>
        <source>Plots unavailable: %1</source>
        <translation>Графики недоступны: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="299"/>
        <source>Frame explorer unavailable: %1</source>
        <translation>Обозреватель систем координат недоступен: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="323"/>
        <source>plugins: %1</source>
        <translation>модули: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="338"/>
        <source>&amp;Session</source>
        <translation>&amp;Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="339"/>
        <source>Start scan</source>
        <translation>Начать скан</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="341"/>
        <source>Pause</source>
        <translation>Пауза</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="342"/>
        <source>Resume</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="343"/>
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="344"/>
        <source>Export observation file...</source>
        <translation>Экспорт файла наблюдений...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="351"/>
        <source>Quit</source>
        <translation>Выход</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="355"/>
        <source>&amp;Help</source>
        <translation>&amp;Справка</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="356"/>
        <source>What is wired to the core</source>
        <translation>Что подключено к ядру</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="362"/>
        <source>Engine wiring</source>
        <translation>Подключение к ядру</translation>
    </message>
    <message>
        <source>connecting...</source>
        <translation type="vanished">подключение...</translation>
    </message>
    <message>
        <source>disconnecting...</source>
        <translation type="vanished">отключение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="439"/>
        <source>%1 connected</source>
        <translation>%1 подключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="439"/>
        <source>%1 disconnected</source>
        <translation>%1 отключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="459"/>
        <source>simulated fault: no reply from %1 (cable pulled)</source>
        <translation>имитация сбоя: %1 не отвечает (отсоединён кабель)</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="461"/>
        <source>fault armed on %1: its next reading fails</source>
        <translation>сбой задан для %1: его следующий отсчёт не удастся</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="591"/>
        <source>scan resumed</source>
        <translation>скан продолжен</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="485"/>
        <source>starting</source>
        <translation>запуск</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="446"/>
        <source>%1: connection failed: %2</source>
        <translation>%1: не удалось подключиться: %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="500"/>
        <source>cannot start the scan: %1</source>
        <translation>не удаётся начать сканирование: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="505"/>
        <source>not connected yet: %1; the scan connects them first</source>
        <translation>ещё не подключены: %1; скан сначала подключит их</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="507"/>
        <source>scan started: %1 points</source>
        <translation>скан начат: %1 точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="537"/>
        <source>Paused. Press Resume to continue.</source>
        <translation>Пауза. Нажмите «Продолжить».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="538"/>
        <source>scan paused</source>
        <translation>скан приостановлен</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="546"/>
        <source>Reconnecting and resuming...</source>
        <translation>Переподключение и продолжение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="556"/>
        <source>abort requested</source>
        <translation>запрошено прерывание</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="560"/>
        <source>running</source>
        <translation>выполняется</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="573"/>
        <source>step %1 stored (%2): %3</source>
        <translation>шаг %1 сохранён (%2): %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="597"/>
        <source>Reading stored: %1. Press Next (F6).</source>
        <translation>Отсчёт сохранён: %1. Нажмите «Далее» (F6).</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="605"/>
        <source>Device fault at step %1: %2. The scan is paused; fix the device (reconnect it if needed) and press Resume: it continues from step %1.</source>
        <translation>Сбой прибора на шаге %1: %2. Скан приостановлен; устраните неисправность (при необходимости переподключите прибор) и нажмите «Продолжить»: скан продолжится с шага %1.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="623"/>
        <source>Scan complete. Results are in the Results panel; export or report them.</source>
        <translation>Скан завершён. Результаты на панели «Результаты»; их можно экспортировать или оформить отчёт.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="626"/>
        <source>scan complete</source>
        <translation>скан завершён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="633"/>
        <source>Scan interrupted: %1. The session is kept in the store.</source>
        <translation>Скан прерван: %1. Сеанс сохранён в хранилище.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="635"/>
        <source>scan interrupted: %1</source>
        <translation>скан прерван: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="718"/>
        <source>Export observation file</source>
        <translation>Экспорт файла наблюдений</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="728"/>
        <source>exported %1</source>
        <translation>экспортировано: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="735"/>
        <source>Calibration report</source>
        <translation>Протокол калибровки</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="741"/>
        <source>report: staralign.app.report is not available yet</source>
        <translation>протокол: модуль staralign.app.report ещё не готов</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="744"/>
        <source>report written: %1</source>
        <translation>протокол записан: %1</translation>
    </message>
</context>
<context>
    <name>ResultsPanel</name>
    <message>
        <location filename="../../app/gui/results.py" line="52"/>
        <source>No results yet</source>
        <extracomment>in arcsec mode a transition with a rotation-vector component above this is shown in DMS (a theodolite frame is turned by tens of degrees: 324393.70&quot; says nothing) rows about the stand&apos;s theodolite frames: after the instrument ones, in grey the table shows at least this many rows (the dock&apos;s minimum height follows)</extracomment>
        <translation>Результатов пока нет</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="56"/>
        <location filename="../../app/gui/results.py" line="234"/>
        <source>Angles in arcsec</source>
        <translation>Углы в угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="59"/>
        <source>Export...</source>
        <translation>Экспорт...</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="60"/>
        <source>Report...</source>
        <translation>Протокол...</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="69"/>
        <source>transition</source>
        <translation>переход</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="69"/>
        <source>angle x</source>
        <translation>угол x</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="69"/>
        <source>angle y</source>
        <translation>угол y</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="69"/>
        <source>angle z</source>
        <translation>угол z</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="70"/>
        <source>sigma dir</source>
        <translation>СКО напр.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="70"/>
        <source>sigma roll</source>
        <translation>СКО разв.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="70"/>
        <source>from</source>
        <translation>от</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="138"/>
        <source>%1: planned (core.planner.predict, %2 points) sigma direction %3&quot; roll %4&quot; (paper rule %5&quot; / %6&quot;); achieved %7&quot; / %8&quot;</source>
        <translation>%1: по плану (core.planner.predict, %2 точек) СКО направления %3&quot; разворота %4&quot; (правило статьи %5&quot; / %6&quot;); достигнуто %7&quot; / %8&quot;</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="157"/>
        <source>%1 transitions; chi2 = %2 with %3 dof</source>
        <translation>переходов: %1; хи-квадрат = %2 при %3 ст. св.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="161"/>
        <source>Not determined yet: %1</source>
        <translation>Пока не определено: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="179"/>
        <source>a theodolite frame of the stand (turned by tens of degrees); the goal is the first row</source>
        <translation>система координат теодолита стенда (повёрнута на десятки градусов); искомая матрица — в первой строке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="182"/>
        <source>a rotation above 1 deg: shown in DMS</source>
        <translation>поворот больше 1°: показан в градусах, минутах, секундах</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="202"/>
        <source>Loop checks: no independent loop among the measured transitions (nothing to close).</source>
        <translation>Проверка контуров: среди измеренных переходов нет независимых контуров (замыкать нечего).</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="215"/>
        <source>Loop checks: </source>
        <translation>Проверка контуров: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="234"/>
        <source>Angles in DMS</source>
        <translation>Углы в ° &apos; &quot;</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="250"/>
        <source>rotation vector: </source>
        <translation>вектор поворота: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="252"/>
        <source>sigma in %1 axes: </source>
        <translation>СКО в осях %1: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="254"/>
        <source>direction / roll: </source>
        <translation>направление / разворот: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="255"/>
        <source>covariance (rad^2, %1 axes):</source>
        <translation>ковариация (рад^2, в осях %1):</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="256"/>
        <source>provenance: </source>
        <translation>происхождение: </translation>
    </message>
</context>
<context>
    <name>ScanPlots</name>
    <message>
        <location filename="../../app/gui/plots.py" line="29"/>
        <source>Cross in the field of view (arrows: 1&quot; = %1)</source>
        <extracomment>residual arrows in the field-of-view plot: 1 arcsec is drawn as this many degrees</extracomment>
        <translation>Крест в поле зрения (стрелки: 1&quot; = %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="32"/>
        <source>x, deg</source>
        <translation>x, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="33"/>
        <source>y, deg</source>
        <translation>y, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="41"/>
        <source>sigma of M[cube &lt;- internal] vs points</source>
        <translation>СКО M[куб &lt;- ВСК] от числа точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="43"/>
        <location filename="../../app/gui/plots.py" line="52"/>
        <source>points taken</source>
        <translation>снято точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="44"/>
        <source>sigma, arcsec</source>
        <translation>СКО, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="48"/>
        <source>direction</source>
        <translation>направление</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="50"/>
        <source>roll</source>
        <translation>разворот</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="51"/>
        <source>chi-square</source>
        <translation>хи-квадрат</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="58"/>
        <source>dof (expected)</source>
        <translation>ст. св. (ожидаемое)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="117"/>
        <source>%1 points: sigma %2&quot;/%3&quot;, chi2 %4 / dof %5</source>
        <translation>%1 точек: СКО %2&quot;/%3&quot;, хи-квадрат %4 / ст. св. %5</translation>
    </message>
</context>
<context>
    <name>SessionPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="328"/>
        <source>Store</source>
        <translation>Хранилище</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="328"/>
        <source>Session</source>
        <translation>Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="329"/>
        <source>Operation</source>
        <translation>Операция</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="329"/>
        <source>Status</source>
        <translation>Состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="330"/>
        <source>Observations</source>
        <translation>Наблюдения</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="331"/>
        <source>Started</source>
        <translation>Начат</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="331"/>
        <source>Engine</source>
        <translation>Расчёт</translation>
    </message>
</context>
<context>
    <name>StandView</name>
    <message>
        <location filename="../../app/gui/view3d.py" line="58"/>
        <source>Loading the 3D view...</source>
        <extracomment>direction from the stand toward the camera (an oblique view from above, T1 nearest) the framed points fill at most 1/FRAME_MARGIN of the view&apos;s width and height</extracomment>
        <translation>Загрузка 3D-вида...</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="64"/>
        <source>Exaggeration</source>
        <translation>Увеличение</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="69"/>
        <source>Misalignments are drawn this many times larger; residual vectors another 10 times</source>
        <translation>Рассогласования показаны во столько раз крупнее; векторы невязок ещё в 10 раз</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="95"/>
        <source>3D view unavailable: %1</source>
        <translation>3D-вид недоступен: %1</translation>
    </message>
</context>
<context>
    <name>WizardPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="180"/>
        <source>Stage I, operation 2a: M[cube &lt;- internal]</source>
        <translation>Этап I, операция 2а: M[куб &lt;- ВСК]</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="183"/>
        <source>Connect the devices, then start the scan.</source>
        <translation>Подключите приборы, затем начните скан.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="196"/>
        <source>Point at:</source>
        <translation>Наведение на:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="197"/>
        <source>Face / circle:</source>
        <translation>Грань / круг:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="198"/>
        <source>Repeats:</source>
        <translation>Повторы:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="203"/>
        <source>Take reading (F5)</source>
        <translation>Снять отсчёт (F5)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="204"/>
        <source>Next (F6)</source>
        <translation>Далее (F6)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="212"/>
        <source> points</source>
        <translation> точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="213"/>
        <source>Start scan</source>
        <translation>Начать скан</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="214"/>
        <source>Pause</source>
        <translation>Пауза</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="215"/>
        <source>Resume</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="216"/>
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <source>%v / %m points</source>
        <translation type="vanished">%v / %m точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="246"/>
        <source>Step %1 of %2</source>
        <translation>Шаг %1 из %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="249"/>
        <source>Mutual sighting: point theodolite %1 at the telescope of %2 and read both circles.</source>
        <translation>Взаимное визирование: наведите теодолит %1 на трубу теодолита %2 и снимите отсчёты по обоим кругам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="252"/>
        <source>theodolite %1</source>
        <translation>теодолит %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="255"/>
        <source>Autocollimation: with theodolite %1, bring the reflected reticle of face %2 of %3 onto the crosshair and read both circles.</source>
        <translation>Автоколлимация: теодолитом %1 совместите отражённое изображение сетки от грани %2 куба %3 с перекрестием и снимите отсчёты по обоим кругам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="262"/>
        <source>Scan point %1: turn the projection theodolite %2 to the node (%3, %4) deg of the cross; read its circles and the star tracker.</source>
        <translation>Точка скана %1: поверните проекционный теодолит %2 на узел (%3, %4) град креста; снимите отсчёты по кругам и показания звёздного датчика.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="266"/>
        <source>star tracker %1, node (%2, %3)</source>
        <translation>звёздный датчик %1, узел (%2, %3)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="288"/>
        <source>%1 of %2 points done</source>
        <translation>снято %1 из %2 точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="291"/>
        <source>%1 of %2 points done, about %3 s left</source>
        <translation>снято %1 из %2 точек, осталось около %3 с</translation>
    </message>
</context>
</TS>

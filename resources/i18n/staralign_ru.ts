<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE TS>
<TS version="2.1" language="ru_RU">
<context>
    <name>BudgetPanel</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="336"/>
        <source>scan points</source>
        <translation>точек скана</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="331"/>
        <source>What-if (paper budget)</source>
        <translation>Что если (бюджет ошибок статьи)</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="337"/>
        <source>repeats of each reading</source>
        <translation>повторов каждого отсчёта</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="338"/>
        <source>single theodolite measurement, arcsec</source>
        <translation>одно измерение теодолитом, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="340"/>
        <source>field of view (low-res tracker), deg</source>
        <translation>поле зрения (прибор низкого разрешения), град</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="342"/>
        <source>field of view (high-res tracker), deg</source>
        <translation>поле зрения (прибор высокого разрешения), град</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="344"/>
        <source>resolution (low), arcsec</source>
        <translation>разрешение (низкое), угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="346"/>
        <source>resolution (high), arcsec</source>
        <translation>разрешение (высокое), угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="363"/>
        <source>result</source>
        <translation>результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="363"/>
        <source>sigma xy</source>
        <translation>СКО xy</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="363"/>
        <source>table</source>
        <translation>таблица</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="363"/>
        <source>variant</source>
        <translation>вариант</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="364"/>
        <source>sigma z</source>
        <translation>СКО z</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="364"/>
        <source>paper model xy / z</source>
        <translation>модель статьи xy / z</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="364"/>
        <source>printed</source>
        <translation>в статье</translation>
    </message>
</context>
<context>
    <name>CampaignLive</name>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="129"/>
        <location filename="../../app/gui/campaign_live.py" line="272"/>
        <source>Add to the campaign</source>
        <translation>Добавить в кампанию</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="171"/>
        <source>Following %1 live: sessions %2.</source>
        <translation>Отслеживается %1: сеансы %2.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="212"/>
        <source>A session of the campaign changed in the store: loading it again...</source>
        <translation>Сеанс кампании изменился в хранилище: загружается заново...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="235"/>
        <source>Updated from the store at %1 (observations per session: %2).</source>
        <translation>Обновлено из хранилища в %1 (наблюдений в сеансах: %2).</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="251"/>
        <source>Not updated from the store: %1 The campaign shown is the one before.</source>
        <translation>Не обновлено из хранилища: %1 Показана прежняя кампания.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="260"/>
        <source>Stopped following the store: %1</source>
        <translation>Хранилище больше не отслеживается: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_live.py" line="273"/>
        <source>New sessions of this campaign&apos;s instruments: %1</source>
        <translation>Новые сеансы приборов этой кампании: %1</translation>
    </message>
    <message numerus="yes">
        <location filename="../../app/gui/campaign_live.py" line="297"/>
        <source>%n new session(s) of this campaign&apos;s instruments in the store: %1.</source>
        <translation>
            <numerusform>%n новый сеанс приборов этой кампании в хранилище: %1.</numerusform>
            <numerusform>%n новых сеанса приборов этой кампании в хранилище: %1.</numerusform>
            <numerusform>%n новых сеансов приборов этой кампании в хранилище: %1.</numerusform>
        </translation>
    </message>
</context>
<context>
    <name>CampaignPanel</name>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="778"/>
        <source>Open files...</source>
        <translation>Открыть файлы...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="779"/>
        <source>Observation files, flight CSVs or a campaign manifest (or drop them here)</source>
        <translation>Файлы наблюдений, полётные CSV или манифест кампании (или перетащите их сюда)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="782"/>
        <source>Stored sessions...</source>
        <translation>Сохранённые сеансы...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="784"/>
        <source>Requirement set...</source>
        <translation>Набор требований...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="786"/>
        <source>Clear</source>
        <translation>Очистить</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="790"/>
        <location filename="../../app/gui/campaign_view.py" line="1037"/>
        <source>No campaign: open observation files or stored sessions, or drop files here.</source>
        <translation>Кампании нет: откройте файлы наблюдений или сохранённые сеансы либо перетащите файлы сюда.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="836"/>
        <source>Euler sequence, scipy conventions: upper case intrinsic, lower case extrinsic</source>
        <translation>Последовательность углов Эйлера: заглавные буквы — повороты вокруг подвижных осей, строчные — вокруг неподвижных</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="839"/>
        <source>Fuse</source>
        <translation>Объединить</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="841"/>
        <source>from</source>
        <translation>от</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="843"/>
        <source>to</source>
        <translation>к</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="846"/>
        <source>What is each session worth?</source>
        <translation>Чего стоит каждый сеанс?</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="847"/>
        <source>The fused sigmas without each session, and with it measured twice: which one to book first</source>
        <translation>Объединённые сигмы без каждого сеанса и с ним, измеренным дважды: какой заказывать первым</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="852"/>
        <source>Euler sequence</source>
        <translation>Последовательность Эйлера</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="856"/>
        <source>Click two frames in the graph (from, then to), or pick them here.</source>
        <translation>Щёлкните две системы координат на графе (от, затем к) или выберите их здесь.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="864"/>
        <source>estimate</source>
        <translation>оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="864"/>
        <source>misalignment x</source>
        <translation>рассогласование x</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="865"/>
        <source>misalignment y</source>
        <translation>рассогласование y</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="865"/>
        <source>misalignment z</source>
        <translation>рассогласование z</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="866"/>
        <source>direction RMS / roll</source>
        <translation>направление СКО / крен</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="866"/>
        <source>path (sources)</source>
        <translation>путь (источники)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="883"/>
        <source>Fused estimate and paths</source>
        <translation>Объединённая оценка и пути</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="885"/>
        <location filename="../../app/gui/campaign_view.py" line="898"/>
        <location filename="../../app/gui/campaign_view.py" line="928"/>
        <source>source</source>
        <translation>источник</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="885"/>
        <location filename="../../app/gui/campaign_view.py" line="928"/>
        <source>stage</source>
        <translation>этап</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="885"/>
        <location filename="../../app/gui/campaign_view.py" line="928"/>
        <source>operation</source>
        <translation>операция</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="886"/>
        <location filename="../../app/gui/campaign_view.py" line="899"/>
        <source>chi2 / dof</source>
        <translation>хи2 / ст. св.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="886"/>
        <location filename="../../app/gui/campaign_view.py" line="900"/>
        <location filename="../../app/gui/campaign_view.py" line="953"/>
        <source>p</source>
        <translation>p</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="886"/>
        <source>frames</source>
        <translation>системы координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="887"/>
        <source>excluded</source>
        <translation>исключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="890"/>
        <source>Sources</source>
        <translation>Источники</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="898"/>
        <source>link</source>
        <translation>связь</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="899"/>
        <source>residual x, y, z</source>
        <translation>невязка x, y, z</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="900"/>
        <source>command</source>
        <translation>команда</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="905"/>
        <location filename="../../app/gui/campaign_view.py" line="1256"/>
        <source>Outliers</source>
        <translation>Выбросы</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="910"/>
        <source>No requirement set: load one (Requirement set...).</source>
        <translation>Набор требований не загружен: загрузите его (Набор требований...).</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="913"/>
        <source>requirement</source>
        <translation>требование</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="913"/>
        <location filename="../../app/gui/campaign_view.py" line="952"/>
        <source>transition</source>
        <translation>переход</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="913"/>
        <source>what</source>
        <translation>что</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="914"/>
        <source>axis</source>
        <translation>ось</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="914"/>
        <source>measured</source>
        <translation>измерено</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="915"/>
        <source>expanded uncertainty (k = 2)</source>
        <translation>расширенная неопределённость (k = 2)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="915"/>
        <source>limit</source>
        <translation>допуск</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="916"/>
        <source>margin</source>
        <translation>запас</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="916"/>
        <location filename="../../app/gui/campaign_view.py" line="954"/>
        <source>result</source>
        <translation>результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="916"/>
        <source>note</source>
        <translation>примечание</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="919"/>
        <source>Requirements</source>
        <translation>Требования</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="924"/>
        <source>Pick two frames and press What is each session worth?</source>
        <translation>Выберите две системы координат и нажмите «Чего стоит каждый сеанс?»</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="929"/>
        <source>RMS sigma now</source>
        <translation>СКО сигм сейчас</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="929"/>
        <source>without it</source>
        <translation>без него</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="930"/>
        <source>measured twice</source>
        <translation>измерен дважды</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="930"/>
        <source>gain</source>
        <translation>выигрыш</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="933"/>
        <source>Session worth</source>
        <translation>Ценность сеансов</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="940"/>
        <source>Compare with an earlier campaign...</source>
        <translation>Сравнить с прежней кампанией...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="941"/>
        <source>The files (or manifest) of the same spacecraft measured before, e.g. before a vibration test: the shift of every common transition</source>
        <translation>Файлы (или манифест) того же КА, измеренного ранее, например до вибрационных испытаний: сдвиг каждого общего перехода</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="946"/>
        <source>No comparison: open the campaign after, then compare it with the one before.</source>
        <translation>Сравнения нет: откройте кампанию «после», затем сравните её с кампанией «до».</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="952"/>
        <source>shift x</source>
        <translation>сдвиг x</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="952"/>
        <source>shift y</source>
        <translation>сдвиг y</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="953"/>
        <source>shift z</source>
        <translation>сдвиг z</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="953"/>
        <source>chi2 / 3</source>
        <translation>хи2 / 3</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="961"/>
        <source>Before / after</source>
        <translation>До / после</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="968"/>
        <source>Click a link in the graph for its provenance.</source>
        <translation>Щёлкните связь на графе, чтобы увидеть её происхождение.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="969"/>
        <source>Link</source>
        <translation>Связь</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="977"/>
        <source>Open observation files</source>
        <translation>Открыть файлы наблюдений</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="978"/>
        <location filename="../../app/gui/campaign_view.py" line="1453"/>
        <source>Observation files, flight CSVs, manifests (*.json *.csv);;All files (*)</source>
        <translation>Файлы наблюдений, полётные CSV, манифесты (*.json *.csv);;Все файлы (*)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="999"/>
        <source>A campaign reads one session store: it has sessions of %1; %2 is another store.</source>
        <translation>Кампания читает одно хранилище сеансов: в ней уже сеансы из %1; %2 — другое хранилище.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1049"/>
        <source>loading...</source>
        <translation>загрузка...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1141"/>
        <source>Refused: these files do not belong to the same instruments. %1 Nothing was added; the campaign shown is the one before.</source>
        <translation>Отказано: эти файлы относятся не к одним и тем же приборам. %1 Ничего не добавлено; показана прежняя кампания.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1144"/>
        <source>Not loaded: %1 Nothing was added; the campaign shown is the one before.</source>
        <translation>Не загружено: %1 Ничего не добавлено; показана прежняя кампания.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1150"/>
        <source>No estimate: %1</source>
        <translation>Оценки нет: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1154"/>
        <source>Not computed: %1</source>
        <translation>Не вычислено: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1156"/>
        <source>Requirement check failed: %1</source>
        <translation>Проверка требований не удалась: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1159"/>
        <source>Not compared: %1</source>
        <translation>Не сравнено: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1178"/>
        <source>%1 sources (%2 excluded), %3 frames, %4 links, instruments %5</source>
        <translation>источников: %1 (исключено %2), систем координат: %3, связей: %4, приборы %5</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1183"/>
        <source>fusion: no redundancy to test (0 degrees of freedom)</source>
        <translation>объединение: нет избыточности для проверки (0 степеней свободы)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1185"/>
        <source>fusion chi2 %1 / %2, p = %3: %4</source>
        <translation>объединение: хи2 %1 / %2, p = %3: %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1188"/>
        <location filename="../../app/gui/campaign_view.py" line="1242"/>
        <location filename="../../app/gui/campaign_view.py" line="1365"/>
        <source>consistent</source>
        <translation>согласовано</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1189"/>
        <location filename="../../app/gui/campaign_view.py" line="1243"/>
        <location filename="../../app/gui/campaign_view.py" line="1366"/>
        <source>NOT consistent</source>
        <translation>НЕ согласовано</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1191"/>
        <source>%1 outliers (see Outliers)</source>
        <translation>выбросов: %1 (см. Выбросы)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1214"/>
        <source>%1 (by %2, %3)</source>
        <translation>%1 (%2, %3)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1221"/>
        <location filename="../../app/gui/campaign_view.py" line="1251"/>
        <source>Exclude...</source>
        <translation>Исключить...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1224"/>
        <source>Include</source>
        <translation>Вернуть</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1234"/>
        <source>Fusion of the ground graph: no redundancy to test, no outliers can be found.</source>
        <translation>Объединение наземного графа: нет избыточности для проверки, выбросы найти нельзя.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1238"/>
        <source>Fusion of the ground graph: chi2 %1 / %2, p = %3 (%4). Outliers: links failing the w-test at p &lt; 0.001; they stay in until excluded.</source>
        <translation>Объединение наземного графа: хи2 %1 / %2, p = %3 (%4). Выбросы: связи, не прошедшие w-тест при p &lt; 0.001; они учитываются, пока их не исключат.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1255"/>
        <source>Outliers (%1)</source>
        <translation>Выбросы (%1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1283"/>
        <source>From %1: click the frame to go to.</source>
        <translation>От %1: щёлкните систему координат назначения.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1295"/>
        <location filename="../../app/gui/campaign_view.py" line="1309"/>
        <source>Pick two different frames.</source>
        <translation>Выберите две разные системы координат.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1299"/>
        <source>Fusing M[%1 &lt;- %2]...</source>
        <translation>Объединение M[%1 &lt;- %2]...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1311"/>
        <source>Computing what each session is worth for M[%1 &lt;- %2]...</source>
        <translation>Вычисляется ценность каждого сеанса для M[%1 &lt;- %2]...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1323"/>
        <source>M[%1 &lt;- %2]: RMS of the three fused sigmas (about %2) with every session, without each one, and with it measured twice (the same set-up and readings again; from the covariances alone). The session at the top gains most: book it first.</source>
        <translation>M[%1 &lt;- %2]: СКО трёх объединённых сигм (относительно осей %2) со всеми сеансами, без каждого из них и с ним, измеренным дважды (та же установка и те же отсчёты ещё раз; только по ковариациям). Верхний сеанс даёт наибольший выигрыш: заказывайте его первым.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1329"/>
        <source>needed</source>
        <translation>необходим</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1353"/>
        <source>%1: fused over every link of the campaign (maximum likelihood); covariance in %2 axes</source>
        <translation>%1: объединение по всем связям кампании (максимальное правдоподобие); ковариация в осях %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1357"/>
        <source>One path: no agreement test.</source>
        <translation>Один путь: проверки согласия нет.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1362"/>
        <source>Agreement of the %1 paths: chi2 %2 / %3, p = %4: %5</source>
        <translation>Согласие %1 путей: хи2 %2 / %3, p = %4: %5</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1371"/>
        <source>(only the first %1 paths are listed)</source>
        <translation>(показаны только первые %1 путей)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1375"/>
        <source>Stage III (%1) against the ground: difference %2 arcsec, chi2 %3 / 3, p = %4</source>
        <translation>Этап III (%1) против наземной оценки: разность %2 угл. с, хи2 %3 / 3, p = %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1380"/>
        <source>fused</source>
        <translation>объединённая</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1380"/>
        <source>all links</source>
        <translation>все связи</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1381"/>
        <source>path %1</source>
        <translation>путь %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1420"/>
        <source>source: %1</source>
        <translation>источник: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1421"/>
        <source>stage %1, operation %2, kind %3</source>
        <translation>этап %1, операция %2, вид %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1426"/>
        <source>file / store: %1</source>
        <translation>файл / хранилище: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1428"/>
        <source>exact statement (no covariance)</source>
        <translation>точное утверждение (без ковариации)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="290"/>
        <location filename="../../app/gui/campaign_view.py" line="1430"/>
        <source>sigma about %1 x, y, z: %2</source>
        <translation>СКО вокруг осей x, y, z системы %1: %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="147"/>
        <source>reading and solving %1 sources</source>
        <extracomment>Euler sequences offered (scipy conventions: upper case intrinsic, lower case extrinsic); the list is editable, any valid sequence is taken link colours by stage; statements (body, seat: exact) grey and dashed, Stage III dashed the layered graph&apos;s geometry (scene units) ``(manifest path, Exclusion)``: written to the manifest before loading [(name, layer, Node)] in LAYERS order Campaign.edge_summaries() [(source, Transition)] Stage III estimates standard QueryResults</extracomment>
        <translation>чтение и решение источников: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="151"/>
        <source>fusing the ground graph</source>
        <translation>объединение наземного графа</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="157"/>
        <source>M[body &lt;- int] and M[int_j &lt;- int_i]</source>
        <translation>M[body &lt;- int] и M[int_j &lt;- int_i]</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="159"/>
        <source>done</source>
        <translation>готово</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="168"/>
        <source>reading and solving the campaign before</source>
        <translation>чтение и решение кампании «до»</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="170"/>
        <source>the shift of every common transition</source>
        <translation>сдвиг каждого общего перехода</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="273"/>
        <source>M = P @ exp([a]x), a about the src axes</source>
        <translation>M = P·exp([a]×), a — вокруг осей исходной системы</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="275"/>
        <source>M = exp([b]x) @ P, b about the dst axes</source>
        <translation>M = exp([b]×)·P, b — вокруг осей целевой системы</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="283"/>
        <source>%1   (covariance in %2 axes)</source>
        <translation>%1   (ковариация в осях %2)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="284"/>
        <source>matrix:</source>
        <translation>матрица:</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="286"/>
        <source>rotation vector (arcsec): %1   angle %2</source>
        <translation>вектор поворота (угл. с): %1   угол %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="293"/>
        <source>nominal mounting (nearest signed axis permutation): %1</source>
        <translation>номинальная установка (ближайшая перестановка осей со знаками): %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="296"/>
        <location filename="../../app/gui/campaign_view.py" line="298"/>
        <source>misalignment about %1 axes:</source>
        <translation>рассогласование вокруг осей %1:</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="307"/>
        <source>Euler %1 (scipy Rotation.as_euler of M[dst &lt;- src]):</source>
        <translation>углы Эйлера %1 матрицы M[dst &lt;- src]:</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="309"/>
        <source>Euler %1 (scipy Rotation.as_euler of M[dst &lt;- src])  GIMBAL LOCK: sigmas meaningless:</source>
        <translation>углы Эйлера %1 матрицы M[dst &lt;- src]  СКЛАДЫВАНИЕ РАМОК: СКО не имеют смысла:</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="315"/>
        <source>about z of %1:</source>
        <translation>вокруг оси z системы %1:</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="316"/>
        <source>  direction RMS    %1  sqrt((sx^2 + sy^2) / 2), the paper&apos;s sigma_XY</source>
        <translation>  СКО направления   %1  √((σx² + σy²) / 2), σXY статьи</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="319"/>
        <source>  direction radial %1  sqrt(sx^2 + sy^2), the boresight&apos;s own pointing error</source>
        <translation>  радиальная ошибка %1  √(σx² + σy²), собственная ошибка наведения оси визирования</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="322"/>
        <source>  roll             %1  sigma about z</source>
        <translation>  разворот         %1  СКО вокруг z</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1433"/>
        <source>estimated jointly with links %1 (one correlated group)</source>
        <translation>оценено совместно со связями %1 (одна коррелированная группа)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1436"/>
        <source>also stated in: %1</source>
        <translation>указано также в: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1447"/>
        <source>Open the campaign after first (Open files... or Stored sessions...).</source>
        <translation>Сначала откройте кампанию «после» («Открыть файлы...» или «Сохранённые сеансы...»).</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1452"/>
        <source>The campaign before</source>
        <translation>Кампания «до»</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1460"/>
        <source>comparing with %1 files...</source>
        <translation>сравнение с файлами (%1)...</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1470"/>
        <source>Before: %1 sources; after: the campaign shown. Shift = Log(M_before^T M_after) in the source frame&apos;s axes, +- 1 sigma; significant when p &lt; %2 (chi2, 3 dof). %3 of %4 transitions shifted significantly.</source>
        <translation>До: источников %1; после: показанная кампания. Сдвиг = Log(M_before^T M_after) в осях исходной системы координат, ±1σ; значим при p &lt; %2 (хи-квадрат, 3 ст. св.). Значимо сдвинулись переходов: %3 из %4.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1476"/>
        <source>note: %1</source>
        <translation>примечание: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1486"/>
        <source>the same readings in both: no shift can show</source>
        <translation>в обеих одни и те же отсчёты: сдвиг не может проявиться</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1489"/>
        <source>not significant</source>
        <translation>незначим</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1489"/>
        <source>SIGNIFICANT</source>
        <translation>ЗНАЧИМ</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1498"/>
        <source>Requirement set</source>
        <translation>Набор требований</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1505"/>
        <source>Requirement set refused: %1</source>
        <translation>Набор требований отклонён: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1517"/>
        <source>%1 requirements loaded; open a campaign to check them.</source>
        <translation>Загружено требований: %1; откройте кампанию, чтобы их проверить.</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1528"/>
        <source>%1: %2 figures checked, %3 fail (expanded uncertainty U = 2 sigma; a misalignment passes when |a| + U &lt;= limit)</source>
        <translation>%1: проверено величин: %2, не выполнено: %3 (расширенная неопределённость U = 2 сигмы; рассогласование проходит, если |a| + U &lt;= допуска)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1542"/>
        <source>pass</source>
        <translation>выполнено</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="1542"/>
        <source>FAIL</source>
        <translation>НЕ ВЫПОЛНЕНО</translation>
    </message>
</context>
<context>
    <name>CombinePanel</name>
    <message>
        <location filename="../../app/gui/sequence.py" line="219"/>
        <source>Combine stored sessions</source>
        <translation>Объединить сохранённые сеансы</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="229"/>
        <source>Combine</source>
        <translation>Объединить</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="230"/>
        <source>Refresh</source>
        <translation>Обновить</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="260"/>
        <source>session %1: %2, %3 observations, %4</source>
        <translation>сеанс %1: %2, наблюдений: %3, %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="265"/>
        <source>, NOT fine</source>
        <translation>, НЕ в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="272"/>
        <source>no complete session of this stand is stored yet</source>
        <translation>завершённых сеансов этого стенда ещё нет</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="299"/>
        <source>Combining sessions %1...</source>
        <translation>Объединение сеансов %1...</translation>
    </message>
</context>
<context>
    <name>DeviceEditor</name>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="281"/>
        <source>arcsec, 1-sigma per axis</source>
        <translation>угл. с, СКО по оси</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="286"/>
        <source>YYYY-MM-DD</source>
        <translation>ГГГГ-ММ-ДД</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="287"/>
        <source>Id:</source>
        <translation>Обозначение:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="288"/>
        <source>Plugin:</source>
        <translation>Модуль:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="292"/>
        <source>internal frame id, e.g. st1.internal</source>
        <translation>обозначение ВСК, например st1.internal</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="293"/>
        <source>Internal frame:</source>
        <translation>Внутренняя СК:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="294"/>
        <source>Field of view (deg):</source>
        <translation>Поле зрения (град):</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="295"/>
        <source>Sigma (arcsec):</source>
        <translation>СКО (угл. с):</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="296"/>
        <source>Model:</source>
        <translation>Модель:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="297"/>
        <source>Serial:</source>
        <translation>Заводской номер:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="298"/>
        <source>Certificate:</source>
        <translation>Свидетельство:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="299"/>
        <source>Verification due:</source>
        <translation>Поверка до:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="301"/>
        <source>Plugin settings</source>
        <translation>Настройки модуля</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="310"/>
        <source>Test connection</source>
        <translation>Проверить связь</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="343"/>
        <source> (failed)</source>
        <translation> (сбой)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="353"/>
        <source>%1 (not installed)</source>
        <translation>%1 (не установлен)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="447"/>
        <source>Connecting to %1...</source>
        <translation>Подключение к %1...</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="456"/>
        <source>Connected: %1</source>
        <translation>Подключено: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="470"/>
        <source>Connection failed: %1</source>
        <translation>Связи нет: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="494"/>
        <source>opened (the device reports no identity)</source>
        <translation>открыт (прибор не сообщает идентификацию)</translation>
    </message>
</context>
<context>
    <name>DevicesPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="91"/>
        <source>device</source>
        <extracomment>columns of the devices table starting width (px) of the columns holding long texts (full text in the tooltips)</extracomment>
        <translation>прибор</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="91"/>
        <source>state</source>
        <translation>состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="93"/>
        <source>last reading</source>
        <translation>последний отсчёт</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="92"/>
        <source>warning</source>
        <translation>предупреждение</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="92"/>
        <source>identity</source>
        <translation>идентификация</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="93"/>
        <source>plugin</source>
        <translation>модуль</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="111"/>
        <source>Connect all</source>
        <translation>Подключить все</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="112"/>
        <source>Connect</source>
        <translation>Подключить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="113"/>
        <source>Disconnect</source>
        <translation>Отключить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="167"/>
        <location filename="../../app/gui/panels.py" line="178"/>
        <source>connected</source>
        <translation>подключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="167"/>
        <location filename="../../app/gui/panels.py" line="178"/>
        <source>disconnected</source>
        <translation>отключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="179"/>
        <source>FAULT (not responding)</source>
        <translation>СБОЙ (не отвечает)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="180"/>
        <source>connecting...</source>
        <translation>подключение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="181"/>
        <source>disconnecting...</source>
        <translation>отключение...</translation>
    </message>
</context>
<context>
    <name>EnvironmentDialog</name>
    <message>
        <location filename="../../app/gui/environment_dialog.py" line="24"/>
        <source>Environmental conditions</source>
        <translation>Условия окружающей среды</translation>
    </message>
    <message>
        <location filename="../../app/gui/environment_dialog.py" line="25"/>
        <source>Air temperature</source>
        <translation>Температура воздуха</translation>
    </message>
    <message>
        <location filename="../../app/gui/environment_dialog.py" line="26"/>
        <source>Air pressure</source>
        <translation>Атмосферное давление</translation>
    </message>
    <message>
        <location filename="../../app/gui/environment_dialog.py" line="27"/>
        <source>Relative humidity</source>
        <translation>Относительная влажность</translation>
    </message>
    <message>
        <location filename="../../app/gui/environment_dialog.py" line="33"/>
        <source>not measured</source>
        <translation>не измерялась</translation>
    </message>
    <message>
        <location filename="../../app/gui/environment_dialog.py" line="34"/>
        <source>%1 to %2 %3; usually %4 to %5 %3</source>
        <translation>от %1 до %2 %3; обычно от %4 до %5 %3</translation>
    </message>
</context>
<context>
    <name>ExcludeDialog</name>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="686"/>
        <source>Exclude a source</source>
        <translation>Исключить источник</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="688"/>
        <source>Leave %1 out of the campaign. Why? (recorded with your name and the time)</source>
        <translation>Исключить %1 из кампании. Почему? (записывается с вашим именем и временем)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="693"/>
        <source>reason, e.g. cube knocked during op 2a</source>
        <translation>причина, например: куб задет во время оп. 2a</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="701"/>
        <source>Exclude</source>
        <translation>Исключить</translation>
    </message>
</context>
<context>
    <name>ExplorerPanel</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="424"/>
        <source>Path and estimate</source>
        <translation>Путь и оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="426"/>
        <source>from</source>
        <translation>от</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="428"/>
        <source>to</source>
        <translation>до</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="441"/>
        <source>Frame graph</source>
        <translation>Граф систем координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="443"/>
        <source>Campaign</source>
        <translation>Кампания</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="445"/>
        <source>3D frames</source>
        <translation>Системы координат в 3D</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="447"/>
        <source>Budget what-if</source>
        <translation>Бюджет ошибок: что если</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="459"/>
        <source>Frames linked by the solution: click a link for its matrix, covariance and source</source>
        <translation>Системы координат, связанные решением: щёлкните связь, чтобы увидеть её матрицу, ковариацию и источник</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="499"/>
        <source>Edge %1</source>
        <translation>Ребро %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="500"/>
        <location filename="../../app/gui/explorer.py" line="526"/>
        <source>sigma (arcsec, %1 axes): </source>
        <translation>СКО (угл. с, в осях %1): </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="503"/>
        <source>covariance (rad^2, %1 axes):</source>
        <translation>ковариация (рад^2, в осях %1):</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="505"/>
        <source>provenance: </source>
        <translation>происхождение: </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="512"/>
        <source>Pick two different frames.</source>
        <translation>Выберите две разные системы координат.</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="516"/>
        <source>%1 and %2 are not connected.</source>
        <translation>%1 и %2 не связаны.</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="519"/>
        <source>Path: </source>
        <translation>Путь: </translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="520"/>
        <source>Along the path</source>
        <translation>Вдоль пути</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="521"/>
        <source>Fused estimate</source>
        <translation>Совместная оценка</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="532"/>
        <source>Loops: none (the measured transitions form a tree).</source>
        <translation>Контуров нет (измеренные переходы образуют дерево).</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="535"/>
        <source>Loop </source>
        <translation>Контур </translation>
    </message>
</context>
<context>
    <name>FrameEditor</name>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="518"/>
        <source>Id:</source>
        <translation>Обозначение:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="519"/>
        <source>Kind:</source>
        <translation>Тип:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="520"/>
        <source>Serial:</source>
        <translation>Заводской номер:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="521"/>
        <source>Description:</source>
        <translation>Описание:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="523"/>
        <source>Calibrated outward face normals in the cube&apos;s axes (empty rows: ideal faces)</source>
        <translation>Откалиброванные внешние нормали граней в осях куба (пустые строки: идеальные грани)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="536"/>
        <source>Import calibration...</source>
        <translation>Импорт калибровки...</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="537"/>
        <source>Ideal normals</source>
        <translation>Идеальные нормали</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="569"/>
        <source>Import face calibration</source>
        <translation>Импорт калибровки граней</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="570"/>
        <source>Calibration (*.json *.csv);;All files (*)</source>
        <translation>Калибровка (*.json *.csv);;Все файлы (*)</translation>
    </message>
</context>
<context>
    <name>FramesView3D</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="163"/>
        <source>3D view of all frames (opens with this tab)</source>
        <extracomment>shortest triad (m); longer on a large stand the frame whose axes the picture is drawn in</extracomment>
        <translation>Все системы координат в 3D (открывается с этой вкладкой)</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="172"/>
        <source>Exaggeration</source>
        <translation>Увеличение</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="177"/>
        <source>Each frame&apos;s deviation from its nominal axes is drawn this many times larger</source>
        <translation>Отклонение каждой системы координат от номинальных осей рисуется во столько раз крупнее</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="182"/>
        <source>Fit all frames</source>
        <translation>Показать все системы</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="199"/>
        <source>X axis</source>
        <translation>ось X</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="199"/>
        <source>Y axis</source>
        <translation>ось Y</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="200"/>
        <source>Z axis</source>
        <translation>ось Z</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="201"/>
        <source>nominal axes</source>
        <translation>номинальные оси</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="202"/>
        <source>Each frame at its object&apos;s place on the stand (m, in %1&apos;s axes); its deviation from the nominal axes x%2</source>
        <translation>Каждая система координат на месте своего объекта на стенде (м, в осях %1); её отклонение от номинальных осей x%2</translation>
    </message>
</context>
<context>
    <name>GraphPicture</name>
    <message>
        <location filename="../../app/gui/explorer.py" line="61"/>
        <source>%1  max sigma %2</source>
        <extracomment>the what-if form&apos;s width (px): the budget table gets the rest the nominal axes in the 3D frames tab</extracomment>
        <translation>%1  наибольшее СКО %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/explorer.py" line="114"/>
        <source>edge colour: max sigma  green &lt; 5&quot;  yellow &lt; 20&quot;  red &gt;= 20&quot;</source>
        <translation>цвет ребра — наибольшее СКО:  зелёный &lt; 5&quot;  жёлтый &lt; 20&quot;  красный &gt;= 20&quot;</translation>
    </message>
</context>
<context>
    <name>GuiOperator</name>
    <message>
        <location filename="../../app/gui/worker.py" line="92"/>
        <source>cannot reject: no session is open</source>
        <extracomment>how often the waiting worker looks whether the scan was aborted meanwhile (s) held by a live-reading poll of the device while it reads (Backend.poll_lock): the answer is passed on only when no poll is reading, so the step&apos;s reading is alone</extracomment>
        <translation>отбраковка невозможна: сеанс не открыт</translation>
    </message>
    <message>
        <location filename="../../app/gui/worker.py" line="97"/>
        <source>not rejected: %1</source>
        <translation>не отбраковано: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/worker.py" line="99"/>
        <source>reading of step %1 rejected (%2); the step will be taken again</source>
        <translation>отсчёт шага %1 отбракован (%2); шаг будет снят заново</translation>
    </message>
</context>
<context>
    <name>LayeredGraph</name>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="445"/>
        <source>internal</source>
        <translation>внутренняя</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="445"/>
        <source>cube</source>
        <translation>куб</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="446"/>
        <source>bracket cube</source>
        <translation>куб кронштейна</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="446"/>
        <source>mount</source>
        <translation>посадочное место</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="447"/>
        <source>seat</source>
        <translation>место установки</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="447"/>
        <source>seat simulator cube</source>
        <translation>куб имитатора места</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="448"/>
        <source>spacecraft cube</source>
        <translation>куб КА</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="448"/>
        <source>body</source>
        <translation>корпус</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="449"/>
        <source>other</source>
        <translation>прочее</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="497"/>
        <source>%1  %2  stage %3 %4 (%5)</source>
        <translation>%1  %2  этап %3 %4 (%5)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="502"/>
        <source>  exact</source>
        <translation>  точно</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="503"/>
        <source>  sigma %1</source>
        <translation>  СКО %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="524"/>
        <source>  serial %1</source>
        <translation>  серийный номер %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="545"/>
        <source>Stage I</source>
        <translation>Этап I</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="545"/>
        <source>Stage II</source>
        <translation>Этап II</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="546"/>
        <source>Stage III (flight, not fused)</source>
        <translation>Этап III (полёт, не объединяется)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="547"/>
        <source>statement (exact)</source>
        <translation>утверждение (точное)</translation>
    </message>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="558"/>
        <source>label: operation, largest sigma</source>
        <translation>подпись: операция, наибольшая сигма</translation>
    </message>
</context>
<context>
    <name>LogPanel</name>
    <message>
        <location filename="../../app/gui/log_panel.py" line="25"/>
        <source>WARNING </source>
        <translation>ВНИМАНИЕ </translation>
    </message>
    <message>
        <location filename="../../app/gui/log_panel.py" line="26"/>
        <source>ERROR </source>
        <translation>ОШИБКА </translation>
    </message>
</context>
<context>
    <name>MainWindow</name>
    <message>
        <location filename="../../app/gui/main_window.py" line="286"/>
        <source>StarAlign - simulated stand</source>
        <extracomment>how often the theodolite the operator turns is read back while a step waits (&lt;= 2 Hz) one refresh of labels, log, plots, results and 3D view every REFRESH_MS (5 Hz): all views are repainted together, the 3D view (a native child window, so its GL composition stays inside it) at most once per refresh default dock sizes (a fresh settings file): the Results dock shows this many table rows, the Log dock takes this share of the bottom area&apos;s width (and never less than LOG_MIN_WIDTH px) the PySide6 modules pyqtgraph binds when it is imported: ``pyqtgraph.Qt`` copies every attribute of the first three (``_copy_attrs``), and so creates every type PySide6 creates lazily, and imports the other three GUI-thread time one turn of the event loop spends creating those types (s) the panels&apos; modules (of this package), imported on the GUI thread one a turn of its event loop after the first paint (each imports Qt); what they import without Qt is in by then &quot;panels&quot; (a window made from :class:`BackendArgs` only): numpy, the core modules the panels import and the backend&apos;s module, no Qt in any; then the backend is made. &quot;plots&quot;: the modules using Qt (pyqtgraph&apos;s and the explorer&apos;s), imported while the GUI thread only waits for them initial widths of the operator tab: wizard, 3D view, plots the left docks&apos; width while their panels are placeholders (about the panels&apos; own)</extracomment>
        <translation>StarAlign - имитатор стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="287"/>
        <location filename="../../app/gui/main_window.py" line="580"/>
        <source>StarAlign - %1</source>
        <translation>StarAlign - %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="299"/>
        <source>Loading the plots...</source>
        <translation>Загрузка графиков...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="306"/>
        <source>Operator</source>
        <translation>Оператор</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="308"/>
        <source>Loading the frame explorer...</source>
        <translation>Загрузка обозревателя систем координат...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="310"/>
        <location filename="../../app/gui/main_window.py" line="636"/>
        <source>Frame explorer</source>
        <translation>Обзор систем координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="314"/>
        <source>Devices</source>
        <translation>Приборы</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="316"/>
        <source>Session</source>
        <translation>Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="320"/>
        <source>Results</source>
        <translation>Результаты</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="322"/>
        <source>Log</source>
        <translation>Журнал</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="357"/>
        <location filename="../../app/gui/main_window.py" line="463"/>
        <location filename="../../app/gui/main_window.py" line="565"/>
        <source>Loading the engine and the views...</source>
        <translation>Загрузка расчётного ядра и видов...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1512"/>
        <source>Connect the devices (not connected yet: %1), then start the scan.</source>
        <translation>Подключите приборы (ещё не подключены: %1), затем начните скан.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1515"/>
        <source>All devices are connected: start the scan.</source>
        <translation>Все приборы подключены: начните скан.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="503"/>
        <source>StarAlign ready on the simulated stand: connect the devices (Devices panel) and press Start scan.</source>
        <translation>StarAlign готов к работе на имитаторе стенда: подключите приборы (панель «Приборы») и нажмите «Начать скан».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="506"/>
        <source>StarAlign ready on stand %1: connect the devices (Devices panel) and press Start scan.</source>
        <translation>StarAlign готов к работе на стенде %1: подключите приборы (панель «Приборы») и нажмите «Начать скан».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="605"/>
        <source>Plots unavailable: %1</source>
        <translation>Графики недоступны: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="628"/>
        <source>Frame explorer unavailable: %1</source>
        <translation>Обозреватель систем координат недоступен: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="654"/>
        <source>plugins: %1</source>
        <translation>модули: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="671"/>
        <source>&amp;Session</source>
        <translation>&amp;Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="672"/>
        <source>Start scan</source>
        <translation>Начать скан</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="674"/>
        <source>Pause</source>
        <translation>Пауза</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="675"/>
        <source>Resume</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="676"/>
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="677"/>
        <source>Export observation file...</source>
        <translation>Экспорт файла наблюдений...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="691"/>
        <source>Quit</source>
        <translation>Выход</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="700"/>
        <source>&amp;Help</source>
        <translation>&amp;Справка</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1650"/>
        <source>environmental conditions kept: stored with the session as it starts</source>
        <translation>условия окружающей среды запомнены: будут сохранены с сеансом при его начале</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1668"/>
        <source>report: the session is not stored yet</source>
        <translation>отчёт: сеанс ещё не сохранён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1000"/>
        <source>%1 connected</source>
        <translation>%1 подключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1000"/>
        <source>%1 disconnected</source>
        <translation>%1 отключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1030"/>
        <source>simulated fault: no reply from %1 (cable pulled)</source>
        <translation>имитация сбоя: %1 не отвечает (отсоединён кабель)</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1032"/>
        <source>fault armed on %1: its next reading fails</source>
        <translation>сбой задан для %1: его следующий отсчёт не удастся</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1406"/>
        <source>scan resumed</source>
        <translation>скан продолжен</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1063"/>
        <source>starting</source>
        <translation>запуск</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="708"/>
        <location filename="../../app/gui/main_window.py" line="902"/>
        <source>About this stand</source>
        <translation>Об этом стенде</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1009"/>
        <source>%1: connection failed: %2</source>
        <translation>%1: не удалось подключиться: %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1079"/>
        <source>cannot start the scan: %1</source>
        <translation>не удаётся начать сканирование: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1084"/>
        <source>not connected yet: %1; the scan connects them first</source>
        <translation>ещё не подключены: %1; скан сначала подключит их</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1086"/>
        <source>scan started: %1 points</source>
        <translation>скан начат: %1 точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1113"/>
        <source>cannot resume session %1: %2</source>
        <translation>нельзя продолжить сеанс %1: %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1107"/>
        <source>resuming session %1</source>
        <translation>продолжение сеанса %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="318"/>
        <source>Stage I sequence</source>
        <translation>Последовательность этапа I</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="562"/>
        <source>The panels could not be built: %1</source>
        <translation>Не удалось построить панели: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="684"/>
        <source>Stand set-up...</source>
        <translation>Настройка стенда...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="687"/>
        <source>Environmental conditions...</source>
        <translation>Условия окружающей среды...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="697"/>
        <source>Si&amp;mulation</source>
        <translation>&amp;Имитация</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="702"/>
        <location filename="../../app/gui/main_window.py" line="876"/>
        <source>The method</source>
        <translation>Методика</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="705"/>
        <location filename="../../app/gui/main_window.py" line="839"/>
        <source>User guide</source>
        <translation>Руководство пользователя</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="711"/>
        <location filename="../../app/gui/main_window.py" line="893"/>
        <source>About StarAlign</source>
        <translation>О программе StarAlign</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="717"/>
        <source>&amp;File</source>
        <translation>&amp;Файл</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="718"/>
        <source>Open observation files...</source>
        <translation>Открыть файлы наблюдений...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="722"/>
        <source>Open stored sessions...</source>
        <translation>Открыть сохранённые сеансы...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="725"/>
        <source>Check a requirement set...</source>
        <translation>Проверить набор требований...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="761"/>
        <source>Open observation files</source>
        <translation>Открыть файлы наблюдений</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="762"/>
        <source>Observation files, flight CSVs, manifests (*.json *.csv);;All files (*)</source>
        <translation>Файлы наблюдений, полётные CSV, манифесты (*.json *.csv);;Все файлы (*)</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="803"/>
        <source>stand profile saved: %1; it opens after this scan (or next start)</source>
        <translation>профиль стенда сохранён: %1; он откроется после этого скана (или при следующем запуске)</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="822"/>
        <source>Fail the next reading of %1</source>
        <translation>Сбой следующего отсчёта %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="823"/>
        <source>Simulated stand only: %1 stops answering at its next reading, as if its cable were pulled</source>
        <translation>Только виртуальный стенд: %1 перестаёт отвечать при следующем отсчёте, как будто выдернут кабель</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="840"/>
        <source>The user guide is in %1</source>
        <translation>Руководство пользователя находится в %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="845"/>
        <source>&lt;b&gt;Frames.&lt;/b&gt; Every instrument has an internal measuring frame (for a star tracker, that of its optics and detector), a mounting frame (its seat) and the frame of its mirror cube. M[j &amp;lt;- i] takes a vector from frame i to frame j: v_j = M v_i. Angles are read in degrees, minutes and seconds, their sigmas in seconds of arc; steps and points are counted from 1.</source>
        <translation>&lt;b&gt;Системы координат.&lt;/b&gt; У каждого прибора есть внутренняя измерительная система координат (у звёздного датчика — система его оптики и детектора), посадочная система (его посадочное место) и система его зеркального куба. M[j &amp;lt;- i] переводит вектор из системы i в систему j: v_j = M v_i. Углы выводятся в градусах, минутах и секундах, их СКО — в угловых секундах; шаги и точки нумеруются с 1.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="851"/>
        <source>&lt;b&gt;Theodolites.&lt;/b&gt; A theodolite autocollimates on a face of a mirror cube (its line of sight along the face normal) or sights another theodolite; each reading is taken on both circles, I and II, so that collimation and index errors cancel. One theodolite is the reference of the stand; the projection theodolite projects an artificial star.</source>
        <translation>&lt;b&gt;Теодолиты.&lt;/b&gt; Теодолит автоколлимирует на грань зеркального куба (визирная ось по нормали к грани) или визирует другой теодолит; каждый отсчёт снимается при обоих кругах, I и II, чтобы исключить коллимационную ошибку и место нуля. Один теодолит — опорный для стенда; проецирующий теодолит проецирует искусственную звезду.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="856"/>
        <source>&lt;b&gt;Stage I, at the instrument&apos;s maker.&lt;/b&gt; Op 1: the seats of the bracket to the bracket cube. Op 2a: the instrument cube to the internal frame by the crosshair scan, the projection theodolite putting the star at 14 to 26 points of a cross over the field of view. Op 2b: the bracket cube, the instrument cube and the internal frame together. Ops 3 and 4: the mounting frame to the internal frame by two paths, and their agreement.</source>
        <translation>&lt;b&gt;Этап I, у изготовителя прибора.&lt;/b&gt; Оп. 1: посадочные места кронштейна к кубу кронштейна. Оп. 2а: куб прибора к внутренней системе координат по сканированию крестом: проецирующий теодолит ставит звезду в 14–26 точек креста по полю зрения. Оп. 2б: куб кронштейна, куб прибора и внутренняя система вместе. Оп. 3 и 4: посадочная система к внутренней двумя путями и их согласие.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="863"/>
        <source>&lt;b&gt;Stage II, on the spacecraft.&lt;/b&gt; Joint measurements link every instrument&apos;s cube to the spacecraft cube and so to the body frame.</source>
        <translation>&lt;b&gt;Этап II, на космическом аппарате.&lt;/b&gt; Совместные измерения связывают куб каждого прибора с кубом аппарата, а через него — со связанной системой координат аппарата.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="865"/>
        <source>&lt;b&gt;Stage III, in flight.&lt;/b&gt; Simultaneous attitudes of two star trackers refine the transition between their internal frames.</source>
        <translation>&lt;b&gt;Этап III, в полёте.&lt;/b&gt; Одновременные ориентации двух звёздных датчиков уточняют переход между их внутренними системами координат.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="867"/>
        <source>&lt;b&gt;Adjustment.&lt;/b&gt; The readings of a session are adjusted together by least squares: every transition comes with its covariance and a chi-square test, every reading with its redundancy and the smallest error that would be detected; a session is fine only when every reading is controlled. The error budget says how good each link is.</source>
        <translation>&lt;b&gt;Уравнивание.&lt;/b&gt; Отсчёты сеанса уравниваются совместно по методу наименьших квадратов: каждый переход получает свою ковариацию и проверку по хи-квадрат, каждый отсчёт — свою избыточность и наименьшую обнаружимую ошибку; сеанс годен, только когда каждый отсчёт проконтролирован. Бюджет ошибок показывает точность каждого звена.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="888"/>
        <source>StarAlign %1
Alignment of a star tracker&apos;s internal frame to its reference cube by theodolite autocollimation and star sightings.</source>
        <translation>StarAlign %1
Юстировка внутренней системы координат звёздного датчика относительно его контрольного куба автоколлимацией теодолитами и наблюдениями звёзд.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1088"/>
        <source>no environmental conditions entered: Session &gt; Environmental conditions... stores them with this session</source>
        <translation>условия окружающей среды не введены: «Сеанс &gt; Условия окружающей среды...» сохранит их с этим сеансом</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1124"/>
        <location filename="../../app/gui/main_window.py" line="1167"/>
        <source>cannot list the stored sessions: %1</source>
        <translation>не удалось получить список сохранённых сеансов: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1178"/>
        <source>%1 combines complete sessions of: %2.</source>
        <translation>%1 объединяет завершённые сеансы операций: %2.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1180"/>
        <source>StarAlign does not know which stored sessions %1 combines.</source>
        <translation>StarAlign не знает, какие сохранённые сеансы объединяет %1.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1199"/>
        <source>combining sessions %1 with %2</source>
        <translation>объединение сеансов %1 операцией %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1210"/>
        <source>Session %1 stored: %2 from sessions %3.</source>
        <translation>Сеанс %1 сохранён: %2 по сеансам %3.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1217"/>
        <source>complete</source>
        <translation>завершён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1260"/>
        <source>Resuming session %1 (%2).</source>
        <translation>Продолжение сеанса %1 (%2).</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1271"/>
        <source>Stage I sequence: %1</source>
        <translation>Последовательность этапа I: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1288"/>
        <source>operator: %1</source>
        <translation>оператор: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1310"/>
        <source>no reading: %1</source>
        <translation>нет отсчёта: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1349"/>
        <source>Paused. Press Resume to continue.</source>
        <translation>Пауза. Нажмите «Продолжить».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1350"/>
        <source>scan paused</source>
        <translation>скан приостановлен</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1358"/>
        <source>Reconnecting and resuming...</source>
        <translation>Переподключение и продолжение...</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1368"/>
        <source>abort requested</source>
        <translation>запрошено прерывание</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1372"/>
        <source>running</source>
        <translation>выполняется</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1388"/>
        <source>step %1 stored (%2): %3</source>
        <translation>шаг %1 сохранён (%2): %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1412"/>
        <source>Reading stored: %1. Press Next (F6).</source>
        <translation>Отсчёт сохранён: %1. Нажмите «Далее» (F6).</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1420"/>
        <source>Device fault at step %1: %2. The scan is paused; fix the device (reconnect it if needed) and press Resume: it continues from step %1.</source>
        <translation>Сбой прибора на шаге %1: %2. Скан приостановлен; устраните неисправность (при необходимости переподключите прибор) и нажмите «Продолжить»: скан продолжится с шага %1.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1448"/>
        <source>Scan complete. Results are in the Results panel; export or report them.</source>
        <translation>Скан завершён. Результаты на панели «Результаты»; их можно экспортировать или оформить отчёт.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1450"/>
        <source>Scan complete: the session is fine. Results are in the Results panel; export or report them.</source>
        <translation>Сканирование завершено: сеанс в порядке. Результаты — на панели «Результаты»; экспортируйте их или составьте отчёт.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1452"/>
        <source>Scan complete, but the session is NOT fine: see Reliability in the Results panel for why and what to do.</source>
        <translation>Сканирование завершено, но сеанс НЕ в порядке: причины и что делать — на вкладке «Надёжность» панели «Результаты».</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1455"/>
        <source>session NOT fine: %1</source>
        <translation>сеанс НЕ в порядке: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1458"/>
        <source>scan complete</source>
        <translation>скан завершён</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1465"/>
        <source>Scan interrupted: %1. The session is kept in the store.</source>
        <translation>Скан прерван: %1. Сеанс сохранён в хранилище.</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1467"/>
        <source>scan interrupted: %1</source>
        <translation>скан прерван: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1614"/>
        <source>Export observation file</source>
        <translation>Экспорт файла наблюдений</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1624"/>
        <source>exported %1</source>
        <translation>экспортировано: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1644"/>
        <source>environmental conditions: start the session first</source>
        <translation>условия окружающей среды: сначала начните сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1641"/>
        <source>environmental conditions stored</source>
        <translation>условия окружающей среды сохранены</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1658"/>
        <source>Calibration report</source>
        <translation>Протокол калибровки</translation>
    </message>
    <message>
        <location filename="../../app/gui/main_window.py" line="1670"/>
        <source>report written: %1</source>
        <translation>протокол записан: %1</translation>
    </message>
</context>
<context>
    <name>Messages</name>
    <message>
        <location filename="../../app/gui/i18n.py" line="24"/>
        <source>complete</source>
        <extracomment>exact source texts (registered for lupdate; looked up by QCoreApplication.translate)</extracomment>
        <translation>завершён</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="25"/>
        <source>running</source>
        <translation>выполняется</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="26"/>
        <source>interrupted</source>
        <translation>прерван</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="27"/>
        <source>aborted</source>
        <translation>прерван оператором</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="28"/>
        <source>failed</source>
        <translation>сбой</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="29"/>
        <source>fault</source>
        <translation>сбой прибора</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="30"/>
        <source>paused</source>
        <translation>приостановлен</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="31"/>
        <source>starting</source>
        <translation>запуск</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="32"/>
        <source>not started</source>
        <translation>не начат</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="33"/>
        <source>excluded</source>
        <translation>исключён</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="35"/>
        <source>sighting</source>
        <translation>визирование</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="36"/>
        <source>autocollimation</source>
        <translation>автоколлимация</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="37"/>
        <source>star</source>
        <translation>звезда</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="39"/>
        <source>reference</source>
        <translation>опорный</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="40"/>
        <source>projection</source>
        <translation>проецирующий</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="41"/>
        <source>autocollimating</source>
        <translation>автоколлимирующий</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="42"/>
        <source>instrument</source>
        <translation>прибор</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="44"/>
        <source>discovered</source>
        <translation>найден</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="45"/>
        <source>loaded</source>
        <translation>загружен</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="47"/>
        <source>the bracket cube</source>
        <translation>куб кронштейна</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="48"/>
        <source>the instrument cube</source>
        <translation>куб прибора</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="49"/>
        <source>the plane-parallel mirror laid on the bracket&apos;s mounting plane (lay it first, reflecting face up, wedge mark as calibrated)</source>
        <translation>плоскопараллельное зеркало на посадочной плоскости кронштейна (сначала положите его отражающей гранью вверх, метка клина — как при калибровке)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="52"/>
        <source>the mirror of the pattern ruler pressed against the class hole and class slot pins (press it home first)</source>
        <translation>зеркало эталонной линейки, прижатой к классным штифтам отверстия и паза (сначала прижмите её до упора)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="55"/>
        <source>centre</source>
        <translation>центр</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="57"/>
        <source>internal</source>
        <translation>ВСК</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="58"/>
        <source>cube</source>
        <translation>куб</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="59"/>
        <source>mount</source>
        <translation>посадочные места</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="60"/>
        <source>bracket</source>
        <translation>кронштейн</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="61"/>
        <source>body</source>
        <translation>корпус</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="62"/>
        <source>mirror</source>
        <translation>зеркало</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="63"/>
        <source>other</source>
        <translation>прочее</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="64"/>
        <source>measured</source>
        <translation>измерен</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="65"/>
        <source>flight</source>
        <translation>полёт</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="67"/>
        <source>temperature</source>
        <translation>температура</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="68"/>
        <source>air pressure</source>
        <translation>атмосферное давление</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="69"/>
        <source>relative humidity</source>
        <translation>относительная влажность</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="70"/>
        <source>no environmental condition given (temperature, pressure, humidity)</source>
        <translation>не задано ни одно условие окружающей среды (температура, давление, влажность)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="73"/>
        <source>this scan&apos;s solution</source>
        <translation>решение этого скана</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="74"/>
        <source>demo operator</source>
        <translation>оператор (демо)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="75"/>
        <source>virtual stand, Stage I</source>
        <translation>виртуальный стенд, этап I</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="76"/>
        <source>sim</source>
        <translation>имитатор</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="78"/>
        <source>scan aborted by the operator</source>
        <translation>скан прерван оператором</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="79"/>
        <source>no reply</source>
        <translation>нет ответа</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="80"/>
        <source>simulated cable pulled</source>
        <translation>имитация: отсоединён кабель</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="81"/>
        <source>the session observes no frame: nothing to determine</source>
        <translation>сеанс не наблюдает ни одной системы координат: определять нечего</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="83"/>
        <source>DeviceError</source>
        <translation>ошибка прибора</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="84"/>
        <source>DeviceTimeout</source>
        <translation>прибор не ответил вовремя</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="85"/>
        <source>DeviceProtocolError</source>
        <translation>ошибка протокола прибора</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="86"/>
        <source>ImpossibleReading</source>
        <translation>невозможный отсчёт</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="87"/>
        <source>DeviceDisconnected</source>
        <translation>нет связи с прибором</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="88"/>
        <source>InstrumentError</source>
        <translation>ошибка инструмента</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="89"/>
        <source>entry_point</source>
        <translation>точка входа</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="90"/>
        <source>api_version</source>
        <translation>версия API</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="91"/>
        <source>import</source>
        <translation>импорт</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="92"/>
        <source>create</source>
        <translation>создание</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="93"/>
        <source>connect</source>
        <translation>подключение</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="94"/>
        <source>read</source>
        <translation>чтение</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="95"/>
        <source>run</source>
        <translation>выполнение</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="96"/>
        <source>call</source>
        <translation>вызов</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="97"/>
        <source>close</source>
        <translation>закрытие</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="98"/>
        <source>connect failed</source>
        <translation>сбой подключения</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="99"/>
        <source>plugin discovery failed</source>
        <translation>сбой поиска модулей</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="100"/>
        <source>closing the devices</source>
        <translation>закрытие приборов</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="101"/>
        <source>loop check failed</source>
        <translation>сбой проверки контуров</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="102"/>
        <source>export failed</source>
        <translation>сбой экспорта</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="103"/>
        <source>report failed</source>
        <translation>сбой составления протокола</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="104"/>
        <source>read failed</source>
        <translation>сбой чтения</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="105"/>
        <source>No such file or directory</source>
        <translation>нет такого файла или устройства</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="106"/>
        <source>Permission denied</source>
        <translation>доступ запрещён</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="107"/>
        <source>Connection refused</source>
        <translation>в соединении отказано</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="109"/>
        <source>Stage I op 1: bracket mounting seats to bracket cube, M[cubeK &lt;- mount]</source>
        <translation>Этап I, оп. 1: посадочные места кронштейна к кубу кронштейна, M[cubeK &lt;- mount]</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="111"/>
        <source>Stage I op 2a: instrument cube to internal frame, M[cube &lt;- int]</source>
        <translation>Этап I, оп. 2а: куб прибора к ВСК, M[cube &lt;- int]</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="113"/>
        <source>Stage I op 2b: bracket cube to instrument cube and internal frame</source>
        <translation>Этап I, оп. 2б: куб кронштейна к кубу прибора и ВСК</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="115"/>
        <source>Stage I ops 3 and 4: M[mount &lt;- int] by two paths</source>
        <translation>Этап I, оп. 3 и 4: M[mount &lt;- int] двумя путями</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="116"/>
        <source>Stage I: autonomous calibration on the maker&apos;s stand (ops 1, 2a, 2b, 3, 4)</source>
        <translation>Этап I: автономная калибровка на стенде изготовителя (оп. 1, 2а, 2б, 3, 4)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="119"/>
        <source>Stage II: joint calibration on the spacecraft</source>
        <translation>Этап II: совместная калибровка на КА</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="120"/>
        <source>Stage II variant 1 (after mounting): spacecraft cube and instrument cubes, M[sc.cube &lt;- cube]</source>
        <translation>Этап II, вариант 1 (после установки): куб КА и кубы приборов, M[sc.cube &lt;- cube]</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="123"/>
        <source>Stage II variant 2 (before mounting): spacecraft cube and seat simulator cubes, M[sc.cube &lt;- sim.cube]</source>
        <translation>Этап II, вариант 2 (до установки): куб КА и кубы имитаторов мест, M[sc.cube &lt;- sim.cube]</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="126"/>
        <source>Stage III: flight calibration, M[int2 &lt;- int1] from simultaneous attitudes</source>
        <translation>Этап III: лётная калибровка, M[int2 &lt;- int1] по одновременным ориентациям</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="130"/>
        <source>Leica GeoCOM theodolite / total station</source>
        <translation>теодолит / тахеометр Leica GeoCOM</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="131"/>
        <source>Manual entry (any theodolite)</source>
        <translation>ручной ввод (любой теодолит)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="132"/>
        <source>Star tracker, StarAlign line protocol STL/1</source>
        <translation>звёздный датчик, строковый протокол StarAlign STL/1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="133"/>
        <source>Simulated projection theodolite (GeoCOM over loopback)</source>
        <translation>имитатор проецирующего теодолита (GeoCOM через локальную петлю)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="134"/>
        <source>Simulated star tracker (STL/1 over loopback)</source>
        <translation>имитатор звёздного датчика (STL/1 через локальную петлю)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="136"/>
        <source>Leica TPS1100/TPS1200/TS/TM/Nova instruments over the GeoCOM ASCII RPC protocol (RS-232, Bluetooth serial, or a serial-over-TCP bridge given as socket://host:port).</source>
        <translation>Приборы Leica TPS1100/TPS1200/TS/TM/Nova по протоколу GeoCOM ASCII RPC (RS-232, последовательный порт через Bluetooth или мост «последовательный порт — TCP», заданный как socket://host:port).</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="140"/>
        <source>The operator reads Hz and V from the display of any theodolite and types them in degrees-minutes-seconds (12°34&apos;56.7&quot; or 12 34 56.7). Readings come from a queue fed by the GUI or the CLI prompt.</source>
        <translation>Оператор считывает Hz и V с дисплея любого теодолита и вводит их в градусах, минутах и секундах (12°34&apos;56.7&quot; или 12 34 56.7). Отсчёты поступают из очереди, которую заполняет окно программы или запрос командной строки.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="144"/>
        <source>Any star tracker (or its test adapter) that speaks the ASCII line protocol STL/1: centroids, unit vectors and attitude quaternion with an XOR checksum. The camera model comes from these settings.</source>
        <translation>Любой звёздный датчик (или его тестовый адаптер), работающий по строковому протоколу ASCII STL/1: центроиды, единичные векторы и кватернион ориентации с контрольной суммой XOR. Модель камеры задаётся этими настройками.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="148"/>
        <source>The leica-geocom driver talking to a simulated instrument on the virtual stand. Without a port, an in-process simulator (shared with sim-star-tracker) is started on loopback.</source>
        <translation>Драйвер leica-geocom, работающий с имитируемым прибором виртуального стенда. Без порта запускается встроенный имитатор (общий с sim-star-tracker) на локальной петле.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="152"/>
        <source>The serial-star-tracker driver talking to a simulated star tracker that sees the star projected by sim-theodolite. Without a port, the shared in-process simulator is used.</source>
        <translation>Драйвер serial-star-tracker, работающий с имитируемым звёздным датчиком, который видит звезду, проецируемую sim-theodolite. Без порта используется общий встроенный имитатор.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="157"/>
        <source>port</source>
        <translation>порт</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="158"/>
        <source>baud</source>
        <translation>скорость, бод</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="159"/>
        <source>timeout_s</source>
        <translation>тайм-аут, с</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="160"/>
        <source>inclination</source>
        <translation>наклон</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="161"/>
        <source>double_precision</source>
        <translation>знаков после запятой</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="162"/>
        <source>checksum</source>
        <translation>контрольная сумма</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="163"/>
        <source>serial</source>
        <translation>серийный номер</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="164"/>
        <source>compensator</source>
        <translation>компенсатор</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="165"/>
        <source>focal_mm</source>
        <translation>фокусное расстояние, мм</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="166"/>
        <source>pitch_um</source>
        <translation>шаг пикселя, мкм</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="167"/>
        <source>width_px</source>
        <translation>ширина, пикс.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="168"/>
        <source>height_px</source>
        <translation>высота, пикс.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="169"/>
        <source>cx_px</source>
        <translation>главная точка по x, пикс.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="170"/>
        <source>cy_px</source>
        <translation>главная точка по y, пикс.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="171"/>
        <source>radius</source>
        <translation>радиус</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="172"/>
        <source>serial port or pyserial URL</source>
        <translation>последовательный порт или URL pyserial</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="173"/>
        <source>GeoCOM default is 19200 8N1</source>
        <translation>по умолчанию в GeoCOM 19200 8N1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="174"/>
        <source>timeout of one request/reply exchange</source>
        <translation>тайм-аут одного обмена «запрос — ответ»</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="175"/>
        <source>TMC inclination program used by read</source>
        <translation>программа наклона TMC при чтении отсчёта</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="176"/>
        <source>decimals of the doubles both sides send, set with COM_SetDoublePrecision on connect (unset: the instrument&apos;s, read with COM_GetDoublePrecision; 15 by default)</source>
        <translation>число знаков после запятой в передаваемых числах, задаётся COM_SetDoublePrecision при подключении (не задано — значение прибора, читается COM_GetDoublePrecision; по умолчанию 15)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="180"/>
        <source>send a CRC-16/ARC checksum with every request and check the one in the reply</source>
        <translation>посылать контрольную сумму CRC-16/ARC с каждым запросом и проверять её в ответе</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="183"/>
        <source>unused (kept for a uniform command line)</source>
        <translation>не используется (оставлен для единообразия командной строки)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="184"/>
        <source>how long read waits for the operator</source>
        <translation>сколько ждать ввода отсчёта оператором</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="185"/>
        <source>model name to record</source>
        <translation>модель прибора для записи</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="186"/>
        <source>serial number to record</source>
        <translation>серийный номер для записи</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="187"/>
        <source>principal point x (default: detector centre)</source>
        <translation>главная точка по x (по умолчанию — центр детектора)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="188"/>
        <source>principal point y (default: detector centre)</source>
        <translation>главная точка по y (по умолчанию — центр детектора)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="189"/>
        <source>radial distortion coefficient of r^2</source>
        <translation>коэффициент радиальной дисторсии при r^2</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="190"/>
        <source>radial distortion coefficient of r^4</source>
        <translation>коэффициент радиальной дисторсии при r^4</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="191"/>
        <source>radial distortion coefficient of r^6</source>
        <translation>коэффициент радиальной дисторсии при r^6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="192"/>
        <source>r is the detector radius divided by f (normalised) or in mm</source>
        <translation>r — радиус на детекторе, делённый на f (нормированный), или в мм</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="194"/>
        <source>URL of a running simulator; empty: start one</source>
        <translation>URL работающего имитатора; пусто — запустить новый</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="195"/>
        <source>string</source>
        <translation>строка</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="196"/>
        <source>integer</source>
        <translation>целое</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="197"/>
        <source>number</source>
        <translation>число</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="198"/>
        <source>boolean</source>
        <translation>да/нет</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="199"/>
        <source>choice</source>
        <translation>выбор</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="200"/>
        <source>measure</source>
        <translation>измерять</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="201"/>
        <source>auto</source>
        <translation>автоматически</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="202"/>
        <source>model</source>
        <translation>по модели</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="203"/>
        <source>on</source>
        <translation>включён</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="204"/>
        <source>off</source>
        <translation>выключен</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="205"/>
        <source>unknown</source>
        <translation>неизвестно</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="206"/>
        <source>normalised</source>
        <translation>нормированный</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="207"/>
        <source>True</source>
        <translation>да</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="208"/>
        <source>False</source>
        <translation>нет</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="210"/>
        <source>M[body &lt;- inertial] via the mounting frame</source>
        <translation>M[body &lt;- inertial] через посадочную СК</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="211"/>
        <source>M[body &lt;- inertial] via the mirror cube</source>
        <translation>M[body &lt;- inertial] через зеркальный куб</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="212"/>
        <source>M[body &lt;- inertial] via the internal frame (flight)</source>
        <translation>M[body &lt;- inertial] через ВСК (в полёте)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="213"/>
        <source>low</source>
        <translation>низкое</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="214"/>
        <source>high</source>
        <translation>высокое</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="215"/>
        <source>mounting frame realised</source>
        <translation>реализация посадочной СК</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="216"/>
        <source>transition by six measurements</source>
        <translation>переход по шести измерениям</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="217"/>
        <source>single theodolite measurement</source>
        <translation>одно измерение теодолитом</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="218"/>
        <source>direction to one star</source>
        <translation>направление на одну звезду</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="219"/>
        <source>footnote *: star tracker attitude, sigma_xy = Delta/40, sigma_z = sigma_xy*2/phi</source>
        <translation>примечание *: ориентация звёздного датчика, σxy = Δ/40, σz = σxy·2/φ</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="227"/>
        <source>Paper Table 2 op 1: autocollimation on the bracket cube, on the plane-parallel mirror laid on the mounting plane (mount Z) and on the pattern-ruler mirror on the class pins.</source>
        <extracomment>operation descriptions, by operation id (the plugins&apos; own text names their Python inputs, which an operator does not need: the translation describes the operation only)</extracomment>
        <translation>Статья, табл. 2, оп. 1: автоколлимация на куб кронштейна, на плоскопараллельное зеркало, положенное на посадочную плоскость (ось Z посадочной СК), и на зеркало эталонной линейки на классных штифтах.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="231"/>
        <source>Paper Table 2 op 2a: autocollimation on the instrument cube and the crosshair star scan projected into the instrument.</source>
        <translation>Статья, табл. 2, оп. 2а: автоколлимация на куб прибора и скан звезды крестом, проецируемой в прибор.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="234"/>
        <source>Paper Table 2 op 2b: both cubes and the star scan: M[cubeK &lt;- int], M[cubeK &lt;- cube].</source>
        <translation>Статья, табл. 2, оп. 2б: оба куба и скан звезды: M[cubeK &lt;- int], M[cubeK &lt;- cube].</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="237"/>
        <source>Paper Table 2 ops 3 and 4: M[mount &lt;- int] by two paths and the chi-square test of their difference (correlations included). Takes no readings.</source>
        <translation>Статья, табл. 2, оп. 3 и 4: M[mount &lt;- int] двумя путями и проверка их разности по хи-квадрат (с учётом корреляций). Отсчётов не снимает.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="240"/>
        <source>Paper Table 2, all ops: ops 1, 2a and 2b in sequence (one plan), then M[mount &lt;- int] by ops 3 and 4 with their consistency test.</source>
        <translation>Статья, табл. 2, все операции: оп. 1, 2а и 2б подряд (один план), затем M[mount &lt;- int] по оп. 3 и 4 с проверкой их согласия.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="243"/>
        <source>Paper section 5: every instrument&apos;s M[body &lt;- int] by the cube path and by the mount path, with the chi-square test of their difference. Takes no readings of its own.</source>
        <translation>Статья, раздел 5: M[body &lt;- int] каждого прибора через куб и через посадочные места, с проверкой их разности по хи-квадрат. Собственных отсчётов не снимает.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="247"/>
        <source>Paper section 5, way 1: mutual sightings between the theodolite stations around the spacecraft and autocollimation on the spacecraft cube and on every installed instrument&apos;s cube.</source>
        <translation>Статья, раздел 5, способ 1: взаимные визирования между стоянками теодолитов вокруг КА и автоколлимация на куб КА и на куб каждого установленного прибора.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="251"/>
        <source>Paper section 5, way 2: the seat simulators (each carrying a mirror cube) on the instruments&apos; seats; mutual sightings and autocollimation on the spacecraft cube and on every simulator&apos;s cube.</source>
        <translation>Статья, раздел 5, способ 2: имитаторы мест (каждый с зеркальным кубом) на посадочных местах приборов; взаимные визирования и автоколлимация на куб КА и на куб каждого имитатора.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="255"/>
        <source>Every star tracker against the reference tracker from simultaneous attitude measurements; every gyro against the reference tracker from angular rates. Takes no stand readings.</source>
        <translation>Каждый звёздный датчик относительно опорного по одновременным измерениям ориентации; каждый гироскоп относительно опорного датчика по угловым скоростям. Отсчётов на стенде не снимает.</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="265"/>
        <source>%1 [%2 %3, %4]</source>
        <extracomment>message templates: a regular expression over the English text and its translation, %1..%n the groups (each translated in turn when it is a known text)</extracomment>
        <translation>%1 [%2 %3, %4]</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="266"/>
        <source>%1 [%2 %3]</source>
        <translation>%1 [%2 %3]</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="267"/>
        <source>%1 (firmware %2)</source>
        <translation>%1 (прошивка %2)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="269"/>
        <source>StarAlign virtual theodolite %1</source>
        <translation>виртуальный теодолит StarAlign %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="270"/>
        <source>virtual theodolite %1</source>
        <translation>виртуальный теодолит %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="271"/>
        <source>virtual star tracker %1</source>
        <translation>виртуальный звёздный датчик %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="273"/>
        <source>virtual stand, Stage I op %1</source>
        <translation>виртуальный стенд, этап I, оп. %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="275"/>
        <source>virtual stand, Stage I set-up %1</source>
        <translation>виртуальный стенд, этап I, установка %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="276"/>
        <source>%1: %2/%3 steps, %4</source>
        <translation>%1: шагов %2/%3, %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="277"/>
        <source>%1  star %2</source>
        <translation>%1  звезда %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="279"/>
        <source>window shown %1 s after start</source>
        <translation>окно показано через %1 с после запуска</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="281"/>
        <source>engine and plugins loaded (Start scan enabled) %1 s after start</source>
        <translation>расчётное ядро и модули загружены («Начать скан» доступна) через %1 с после запуска</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="284"/>
        <source>engine, plots and 3D view loaded %1 s after start</source>
        <translation>расчётное ядро, графики и 3D-вид загружены через %1 с после запуска</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="286"/>
        <source>%1: expected a number in %2, got %3</source>
        <translation>%1: ожидалось число в %2, введено %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="289"/>
        <source>%1 %2 %3 is not plausible: expected %4 to %5 %6</source>
        <translation>%1 %2 %3 неправдоподобно: ожидается от %4 до %5 %6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="292"/>
        <source>%1 %2 %3 is outside the usual laboratory range %4 to %5 %6</source>
        <translation>%1 %2 %3 вне обычного для лаборатории диапазона от %4 до %5 %6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="298"/>
        <source>Collimate %1 on the telescope of %2 (mutual sighting %3), circle %4, reading %5 of %6</source>
        <translation>Наведите %1 на трубу %2 (взаимное визирование %3), круг %4, отсчёт %5 из %6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="302"/>
        <source>Autocollimate %1 on %2 (face %3 of %4), circle %5, reading %6 of %7</source>
        <translation>Автоколлимация теодолитом %1 на %2 (грань %3 системы %4), круг %5, отсчёт %6 из %7</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="306"/>
        <source>Set %1 to Hz %2, V %3 (%4), project the star into %5, read %6 and the tracker&apos;s star vector; circle %7, reading %8 of %9</source>
        <translation>Установите %1 на Hz %2, V %3 (%4), спроецируйте звезду в %5, снимите отсчёт %6 и вектор звезды датчика; круг %7, отсчёт %8 из %9</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="309"/>
        <source>node %1: %2, field of view x %3, y %4</source>
        <translation>узел %1: %2, поле зрения x %3, y %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="312"/>
        <source>Turn %1 until the star is on the boresight of %2 (within %3), circle I; nominal Hz %4 deg, V %5 deg</source>
        <translation>Поворачивайте %1, пока звезда не окажется на оси визирования %2 (в пределах %3), круг I; номинально Hz %4 град, V %5 град</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="315"/>
        <source>Turn %1 until the star is on the boresight of %2 (within %3), circle I</source>
        <translation>Поворачивайте %1, пока звезда не окажется на оси визирования %2 (в пределах %3), круг I</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="319"/>
        <source>The star is %1 from the boresight of %2 (x %3 deg, y %4 deg in its field of view): turn %5 until it is within %6</source>
        <translation>Звезда в %1 от оси визирования %2 (x %3 град, y %4 град в его поле зрения): поворачивайте %5, пока она не будет в пределах %6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="322"/>
        <source>cannot open %1</source>
        <translation>не удаётся открыть %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="324"/>
        <source>[Errno %1] could not open port %2</source>
        <translation>[ошибка ОС %1] не удалось открыть порт %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="326"/>
        <source>[Errno %1] %2</source>
        <translation>[ошибка ОС %1] %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="327"/>
        <source>not opened: %1 failed</source>
        <translation>не открыт: сбой %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="330"/>
        <source>plugin %1 [%2]: %3 failed: %4</source>
        <translation>модуль %1 [%2]: сбой на этапе «%3»: %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="332"/>
        <source>plugin %1: %2 failed: %3</source>
        <translation>модуль %1: сбой на этапе «%2»: %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="334"/>
        <source>device %1 (plugin %2): %3 failed: %4</source>
        <translation>прибор %1 (модуль %2): сбой на этапе «%3»: %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="338"/>
        <source>observations[%1] %2 tracker %3 %4, circle %5, repeat %6: %7</source>
        <translation>observations[%1] датчик %2: %3 %4, круг %5, повтор %6: %7</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="342"/>
        <source>observations[%1] %2 tracker %3 %4, circle %5: %6</source>
        <translation>observations[%1] датчик %2: %3 %4, круг %5: %6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="345"/>
        <source>observations[%1] %2 %3 %4, circle %5, repeat %6: %7</source>
        <translation>observations[%1] %2: %3 %4, круг %5, повтор %6: %7</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="347"/>
        <source>observations[%1] %2 %3 %4, circle %5: %6</source>
        <translation>observations[%1] %2: %3 %4, круг %5: %6</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="348"/>
        <source>%1 point %2</source>
        <translation>%1, точка %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="350"/>
        <source>%1: faces %2 (%3) and %4 (%5) could be swapped undetected</source>
        <translation>%1: грани %2 (%3) и %4 (%5) можно перепутать незаметно</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="352"/>
        <source>%1 session %2</source>
        <translation>%1, сеанс %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="354"/>
        <source>internal frame realised (%1 points)</source>
        <translation>реализация ВСК (точек: %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="356"/>
        <source>transition by %1 measurements</source>
        <translation>переход по %1 измерениям</translation>
    </message>
    <message>
        <location filename="../../app/gui/i18n.py" line="360"/>
        <source>instrument &apos;%1&apos; has no star observations, so its internal frame &apos;%2&apos; cannot be determined: project the star at two or more scan points (or remove the instrument from the session)</source>
        <translation>у прибора «%1» нет наблюдений звезды, поэтому его ВСК «%2» не определить: спроецируйте звезду хотя бы в двух точках скана (или исключите прибор из сеанса)</translation>
    </message>
</context>
<context>
    <name>OffscreenView</name>
    <message>
        <location filename="../../app/gui/view3d.py" line="402"/>
        <source>Follow the scan</source>
        <extracomment>direction from the stand toward the camera (an oblique view from above, T1 nearest) the framed points fill at most 1/FRAME_MARGIN of the view&apos;s width and height room kept in view around a theodolite&apos;s label (m from its head) at most this many renders a second the render thread&apos;s (and its rasteriser threads&apos;) niceness: below the GUI thread threads of Mesa&apos;s software rasteriser (llvmpipe) when the process has not set any the detector, drawn enlarged above the tracker: its side (m) and height over the tracker the picture&apos;s formats, looked up here on the GUI thread: the render thread then touches no Qt type or enum for the first time (PySide6 creates them lazily, not thread-safely)</extracomment>
        <translation>Следить</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="404"/>
        <source>The camera frames the reading being taken; dragging the view (orbit) or the wheel (zoom) stops this</source>
        <translation>Камера показывает снимаемый отсчёт; перетаскивание вида (вращение) или колесо мыши (масштаб) отключают это</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="508"/>
        <source>3D view unavailable: %1</source>
        <translation>3D-вид недоступен: %1</translation>
    </message>
</context>
<context>
    <name>PromptPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="554"/>
        <source>Operator action</source>
        <translation>Действие оператора</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="579"/>
        <source>Confirm</source>
        <translation>Подтвердить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="580"/>
        <source>Retake</source>
        <translation>Повторить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="581"/>
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="594"/>
        <source>Point %1 and read it: type the reading.</source>
        <translation>Наведите %1 и снимите отсчёт: введите его.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="595"/>
        <source>Point %1, then press Confirm.</source>
        <translation>Наведите %1, затем нажмите «Подтвердить».</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="597"/>
        <source>step %1, circle %2, reading %3 of %4</source>
        <translation>шаг %1, круг %2, отсчёт %3 из %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="602"/>
        <source>Set Hz %1, V %2 on circle %3</source>
        <translation>Установите Hz %1, V %2 на круге %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="605"/>
        <source>, within %1</source>
        <translation>, с допуском %1</translation>
    </message>
</context>
<context>
    <name>ReadingForm</name>
    <message>
        <location filename="../../app/gui/reading_form.py" line="205"/>
        <source>e.g. 123 45 06.7 or 123.75186</source>
        <translation>например, 123 45 06.7 или 123.75186</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="208"/>
        <source>The face the theodolite was read on (circle left = I)</source>
        <translation>Круг, при котором снят отсчёт (круг лево = I)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="209"/>
        <source>Hz:</source>
        <translation>Hz:</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="210"/>
        <source>V:</source>
        <translation>V:</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="211"/>
        <source>Face:</source>
        <translation>Круг:</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="214"/>
        <source>Face I:</source>
        <translation>Круг I:</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="220"/>
        <source>Repeats of this pointing</source>
        <translation>Повторы этого наведения</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="228"/>
        <source>step</source>
        <translation>шаг</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="228"/>
        <source>Hz (face I)</source>
        <translation>Hz (КЛ)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="228"/>
        <source>V (face I)</source>
        <translation>V (КЛ)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="229"/>
        <source>dHz on sky</source>
        <translation>ΔHz на небе</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="229"/>
        <source>dV</source>
        <translation>ΔV</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="229"/>
        <source>note</source>
        <translation>примечание</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="244"/>
        <source>Accept</source>
        <translation>Принять</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="245"/>
        <source>Retake</source>
        <translation>Переснять</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="246"/>
        <source>Reject reading...</source>
        <translation>Отбраковать отсчёт...</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="247"/>
        <source>Reject the selected stored reading: it stays in the store, excluded, with your reason, and its step is taken again</source>
        <translation>Отбраковать выбранный сохранённый отсчёт: он остаётся в хранилище, исключённым, с указанной причиной, а его шаг снимается заново</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="250"/>
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="319"/>
        <source>  (converted from face II)</source>
        <translation>  (приведено от круга II)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="329"/>
        <source>typed, not stored</source>
        <translation>введён, не сохранён</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="333"/>
        <source> (try %1)</source>
        <translation> (попытка %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="334"/>
        <source>rejected</source>
        <translation>отбракован</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="336"/>
        <source>outlying (3 sigma)</source>
        <translation>выброс (3 сигмы)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="370"/>
        <source>instrument sigma %1&quot;</source>
        <translation>СКО прибора %1&quot;</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="371"/>
        <source>instrument sigma unknown</source>
        <translation>СКО прибора неизвестно</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="373"/>
        <source>No reading of this pointing on face %1 yet; %2</source>
        <translation>Отсчётов этого наведения при круге %1 ещё нет; %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="375"/>
        <source>n = %1, mean Hz %2, V %3 (face I)</source>
        <translation>n = %1, среднее Hz %2, V %3 (КЛ)</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="385"/>
        <source>RMS Hz on sky %1, V %2; 3 sigma %3 / %4; %5</source>
        <translation>СКО Hz на небе %1, V %2; 3 сигмы %3 / %4; %5</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="395"/>
        <source>%1 outlying repeat(s) beyond 3 sigma: retake, or reject the stored one</source>
        <translation>выбросов за 3 сигмы: %1; переснимите или отбракуйте сохранённый</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="431"/>
        <source>Reject the reading of step %1 (Hz %2, V %3, face %4)? It stays in the store, excluded from the solution, and the step is taken again.</source>
        <translation>Отбраковать отсчёт шага %1 (Hz %2, V %3, круг %4)? Он остаётся в хранилище, исключённым из решения, а шаг снимается заново.</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="447"/>
        <source>rejecting the reading of step %1...</source>
        <translation>отбраковка отсчёта шага %1...</translation>
    </message>
</context>
<context>
    <name>ReasonDialog</name>
    <message>
        <location filename="../../app/gui/reading_form.py" line="154"/>
        <source>Reject reading</source>
        <extracomment>the factor of the instrument&apos;s sigma at which a repeat is flagged as outlying an RMS of the repeats above this many sigmas of the instrument is shown in red</extracomment>
        <translation>Отбраковка отсчёта</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="162"/>
        <source>e.g. theodolite bumped, reticle not sharp</source>
        <translation>например, задели теодолит, сетка не резкая</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="163"/>
        <source>Reason (kept in the audit log):</source>
        <translation>Причина (сохраняется в журнале аудита):</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="167"/>
        <source>Reject</source>
        <translation>Отбраковать</translation>
    </message>
    <message>
        <location filename="../../app/gui/reading_form.py" line="168"/>
        <source>Cancel</source>
        <translation>Отмена</translation>
    </message>
</context>
<context>
    <name>ResultsPanel</name>
    <message>
        <location filename="../../app/gui/results.py" line="112"/>
        <source>No results yet</source>
        <extracomment>in arcsec mode a transition with a rotation-vector component above this is shown in DMS (a theodolite frame is turned by tens of degrees: 324393.70&quot; says nothing) rows about the stand&apos;s theodolite frames: after the instrument ones, in grey the table shows at least this many rows (the dock&apos;s minimum height follows) verdict colours: fine, NOT fine, not assessed; rows of uncontrolled readings and outliers the tabs of the panel columns of the uncontrolled-readings table and of the readings table rows of the readings table filled by one part of :meth:`ResultsPanel.verdict_parts` the widest line the detail shows unwrapped: a row of a rotation matrix</extracomment>
        <translation>Результатов пока нет</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="116"/>
        <location filename="../../app/gui/results.py" line="831"/>
        <source>Angles in arcsec</source>
        <translation>Углы в угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="119"/>
        <source>Export...</source>
        <translation>Экспорт...</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="120"/>
        <source>Report...</source>
        <translation>Протокол...</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="135"/>
        <source>transition</source>
        <translation>переход</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="135"/>
        <source>angle x</source>
        <translation>угол x</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="135"/>
        <source>angle y</source>
        <translation>угол y</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="135"/>
        <source>angle z</source>
        <translation>угол z</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="136"/>
        <source>sigma dir</source>
        <translation>СКО напр.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="136"/>
        <source>sigma roll</source>
        <translation>СКО разв.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="136"/>
        <source>source</source>
        <translation>источник</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="167"/>
        <source>Transitions</source>
        <translation>Переходы</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="173"/>
        <location filename="../../app/gui/results.py" line="184"/>
        <source>step</source>
        <translation>шаг</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="173"/>
        <location filename="../../app/gui/results.py" line="184"/>
        <source>theodolite</source>
        <translation>теодолит</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="173"/>
        <location filename="../../app/gui/results.py" line="184"/>
        <source>target</source>
        <translation>цель</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="173"/>
        <location filename="../../app/gui/results.py" line="184"/>
        <source>circle</source>
        <translation>круг</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="174"/>
        <location filename="../../app/gui/results.py" line="185"/>
        <source>reading</source>
        <translation>отсчёт</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="174"/>
        <location filename="../../app/gui/results.py" line="185"/>
        <source>r</source>
        <translation>r</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="174"/>
        <location filename="../../app/gui/results.py" line="186"/>
        <source>MDB</source>
        <translation>МОО</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="174"/>
        <source>if wrong</source>
        <translation>при ошибке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="181"/>
        <location filename="../../app/gui/results.py" line="390"/>
        <location filename="../../app/gui/results.py" line="394"/>
        <source>Reliability</source>
        <translation>Надёжность</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="185"/>
        <source>residual</source>
        <translation>невязка</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="185"/>
        <source>w</source>
        <translation>w</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="186"/>
        <source>MDB moves result</source>
        <translation>МОО сдвигает результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="186"/>
        <source>state</source>
        <translation>состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="187"/>
        <source>measured minus adjusted, arcsec (in the reading&apos;s own circle)</source>
        <translation>измеренное минус уравненное, угл. с (по кругу самого отсчёта)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="188"/>
        <source>normalised residual: beyond 3.5 the reading does not fit the others</source>
        <translation>нормированная невязка: больше 3,5 — отсчёт не согласуется с остальными</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="190"/>
        <source>redundancy number: how far the other readings check this one (1 fully, 0 not at all; below 0.1 uncontrolled)</source>
        <translation>доля избыточности: насколько этот отсчёт проверяется остальными (1 — полностью, 0 — никак; меньше 0,1 — не контролируется)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="192"/>
        <source>minimal detectable bias: the smallest error in this reading the tests would catch</source>
        <translation>минимальная обнаружимая ошибка: наименьшая ошибка этого отсчёта, которую заметят проверки</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="194"/>
        <source>how far an error of one MDB that the tests miss moves a result</source>
        <translation>насколько сдвигает результат не замеченная проверками ошибка величиной в МОО</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="197"/>
        <source>Readings</source>
        <translation>Отсчёты</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="252"/>
        <source>%1: planned (accuracy planner, %2 points) sigma direction %3&quot; roll %4&quot; (paper rule %5&quot; / %6&quot;); achieved %7&quot; / %8&quot;</source>
        <translation>%1: по плану (планировщик точности, %2 точек) СКО направления %3&quot; разворота %4&quot; (правило статьи %5&quot; / %6&quot;); достигнуто %7&quot; / %8&quot;</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="273"/>
        <source>%1 transitions; chi2 = %2 with %3 dof</source>
        <translation>переходов: %1; хи-квадрат = %2 при %3 ст. св.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="277"/>
        <source>Not determined yet: %1</source>
        <translation>Пока не определено: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="296"/>
        <source>Session %1: %2 from sessions %3: %4 transitions stored</source>
        <translation>Сеанс %1: %2 по сеансам %3: сохранено переходов: %4</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="308"/>
        <source>Input sessions NOT fine: %1</source>
        <translation>Исходные сеансы НЕ в порядке: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="384"/>
        <source>The verdict on the session appears here when the scan is complete and solved.</source>
        <translation>Заключение о сеансе появится здесь, когда сканирование будет завершено и уравнено.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="393"/>
        <source>Session not assessed</source>
        <translation>Сеанс не оценён</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="396"/>
        <source>Session fine</source>
        <translation>Сеанс в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="397"/>
        <source>Reliability: fine</source>
        <translation>Надёжность: в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="401"/>
        <source>Session NOT fine: 1 reason (see Reliability)</source>
        <translation>Сеанс НЕ в порядке: 1 причина (см. «Надёжность»)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="402"/>
        <source>Session NOT fine: %1 reasons (see Reliability)</source>
        <translation>Сеанс НЕ в порядке: причин — %1 (см. «Надёжность»)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="404"/>
        <source>Reliability: NOT fine</source>
        <translation>Надёжность: НЕ в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="404"/>
        <source>Session NOT fine</source>
        <translation>Сеанс НЕ в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="434"/>
        <source>%1 depends on 1 reading that nothing else checks: a mistake in it would go into the result unseen</source>
        <translation>%1 зависит от 1 отсчёта, который ничем не проверяется: ошибка в нём незаметно войдёт в результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="436"/>
        <source>%1 depends on %2 readings that nothing else checks: a mistake in one of them would go into the result unseen</source>
        <translation>%1 зависит от отсчётов, которые ничем не проверяются (%2): ошибка в любом из них незаметно войдёт в результат</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="444"/>
        <source>%1: this reading does not fit the others (w = %2, the limit is 3.5): check the set-up and take it again</source>
        <translation>%1: этот отсчёт не согласуется с остальными (w = %2, допуск 3,5): проверьте установку и повторите его</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="451"/>
        <source>the readings agree better than the instruments&apos; stated accuracy allows (chi-square %1 for %2 degrees of freedom, p = %3): readings copied, or the stated sigmas too pessimistic</source>
        <translation>отсчёты согласуются лучше, чем допускает заявленная точность приборов (хи-квадрат %1 при %2 степенях свободы, p = %3): отсчёты скопированы или заявленные СКО завышены</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="455"/>
        <source>the readings scatter more than the instruments&apos; stated accuracy (chi-square %1 for %2 degrees of freedom, p = %3): a blunder, or the stated sigmas too optimistic</source>
        <translation>разброс отсчётов больше заявленной точности приборов (хи-квадрат %1 при %2 степенях свободы, p = %3): грубая ошибка или заявленные СКО занижены</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="462"/>
        <source>cube face angle check failed: %1</source>
        <translation>контроль угла между гранями куба не пройден: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="465"/>
        <source>the adjustment did not converge: %1</source>
        <translation>уравнивание не сошлось: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="475"/>
        <source>step %1, %2</source>
        <translation>шаг %1, %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="476"/>
        <source>step %1</source>
        <translation>шаг %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="481"/>
        <source>star tracker %1 on scan point %2</source>
        <translation>звёздный датчик %1 в точке сканирования %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="484"/>
        <source>%1 autocollimation on %2 face %3</source>
        <translation>%1: автоколлимация на %2, грань %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="488"/>
        <source>%1 sighting %2</source>
        <translation>%1: визирование на %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="490"/>
        <source>%1 on scan point %2</source>
        <translation>%1 в точке сканирования %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="496"/>
        <source>Hz (horizontal circle)</source>
        <translation>Hz (горизонтальный круг)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="498"/>
        <source>V (vertical circle)</source>
        <translation>V (вертикальный круг)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="499"/>
        <source>star %1 (across the star vector)</source>
        <translation>звезда, %1 (поперёк вектора звезды)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="505"/>
        <source>%1, %2</source>
        <translation>%1, %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="507"/>
        <source>%1, circle %2, %3</source>
        <translation>%1, круг %2, %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="528"/>
        <source>wholly into %1</source>
        <translation>целиком в %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="529"/>
        <location filename="../../app/gui/results.py" line="537"/>
        <source>%1 on %2</source>
        <translation>%1 в %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="533"/>
        <source>none rests on it</source>
        <translation>ни один переход от него не зависит</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="536"/>
        <source>no result</source>
        <translation>результатов не сдвигает</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="541"/>
        <source>not detectable</source>
        <translation>не обнаружима</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="544"/>
        <source>tracker %1</source>
        <translation>датчик %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="554"/>
        <source>%1 point %2</source>
        <translation>%1, точка %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="573"/>
        <source>redundancy number r = %1, MDB %2</source>
        <translation>доля избыточности r = %1, МОО %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="580"/>
        <source>an undetected error of one MDB moves %1 by %2</source>
        <translation>необнаруженная ошибка величиной в МОО сдвигает %1 на %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="582"/>
        <source>an error goes wholly into %1</source>
        <translation>ошибка целиком входит в %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="583"/>
        <source>stored as: %1</source>
        <translation>в хранилище: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="600"/>
        <source>uncontrolled</source>
        <translation>не контролируется</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="602"/>
        <source>OUTLIER</source>
        <translation>ВЫБРОС</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="645"/>
        <source>Autocollimated faces: read each face on both circles (face left and face right), or autocollimate a third face of the cube.</source>
        <translation>Автоколлимируемые грани: снимайте каждую грань при обоих кругах (КЛ и КП) или автоколлимируйте третью грань куба.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="649"/>
        <source>Mutual sightings: read each sighting on both circles, and sight the other pairs of theodolites too.</source>
        <translation>Взаимные визирования: снимайте каждое визирование при обоих кругах и визируйте также остальные пары теодолитов.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="652"/>
        <source>Scan points: take each point twice (repeats), or on both faces.</source>
        <translation>Точки сканирования: снимайте каждую точку дважды (повторы) или при обоих кругах.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="662"/>
        <source>This solution was stored without a reliability check (stored before StarAlign checked it, or the operation&apos;s own processing): whether every reading is checked by the others is not known. Solve the session again to check it.</source>
        <translation>Это решение сохранено без проверки надёжности (до того, как StarAlign стал её выполнять, или собственной обработкой операции): проверяется ли каждый отсчёт остальными — неизвестно. Уравняйте сеанс заново, чтобы проверить.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="668"/>
        <source>Why:</source>
        <translation>Почему:</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="672"/>
        <source>No outlier, the chi-square test passes, every cube face angle agrees and every reading is checked by the others.</source>
        <translation>Выбросов нет, тест хи-квадрат пройден, углы между гранями кубов согласуются, и каждый отсчёт проверяется остальными.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="678"/>
        <source>Uncontrolled readings (%1, in the table):</source>
        <translation>Неконтролируемые отсчёты (%1, в таблице):</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="680"/>
        <source>nothing else in this session checks them (redundancy number r below %1). A mistake in one of them (a wrong face or target, a misread circle, a bumped instrument) passes every test and goes into the result unseen. MDB is the smallest error the tests would catch; &quot;not detectable&quot;: none.</source>
        <translation>в этом сеансе их ничто не проверяет (доля избыточности r меньше %1). Ошибка в любом из них (не та грань или цель, неверно взятый отсчёт, сбитый прибор) проходит все проверки и незаметно входит в результат. МОО — минимальная обнаружимая ошибка, наименьшая ошибка, которую заметят проверки; «не обнаружима»: никакая.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="686"/>
        <source>Remedy:</source>
        <translation>Что делать:</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="687"/>
        <source>Then measure the session again.</source>
        <translation>Затем выполните сеанс заново.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="690"/>
        <source>Every reading is controlled: smallest redundancy number r = %1 (r of 1: fully checked, 0: not at all); largest MDB %2 (%3).</source>
        <translation>Все отсчёты контролируются: наименьшая доля избыточности r = %1 (r = 1: полностью проверен, 0: не проверен); наибольшая МОО %2 (%3).</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="702"/>
        <source>%1: an error of one MDB in a checked reading that the tests miss moves it by up to %2 (%3).</source>
        <translation>%1: не замеченная проверками ошибка величиной в МОО в контролируемом отсчёте сдвигает его не более чем на %2 (%3).</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="708"/>
        <source>Note:</source>
        <translation>Примечание:</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="709"/>
        <source>face labels the readings cannot check: %1. Make sure each theodolite looks at the face the plan names: a swap would not show in any test.</source>
        <translation>обозначения граней, которые отсчёты не проверяют: %1. Убедитесь, что каждый теодолит наведён на грань, указанную в плане: перестановка не проявится ни в одной проверке.</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="714"/>
        <source>Tests: w-test size alpha = %1, power %2 (delta0 = %3).</source>
        <translation>Проверки: уровень значимости w-теста α = %1, мощность %2 (δ0 = %3).</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="736"/>
        <source>input session %1: not assessed</source>
        <translation>исходный сеанс %1: не оценён</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="738"/>
        <source>input session %1: fine</source>
        <translation>исходный сеанс %1: в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="740"/>
        <source>input session %1: NOT fine (%2 uncontrolled readings, %3 reasons): this result inherits it</source>
        <translation>исходный сеанс %1: НЕ в порядке (неконтролируемых отсчётов: %2, причин: %3): этот результат это наследует</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="753"/>
        <source>a theodolite frame of the stand (turned by tens of degrees); the goal is the first row</source>
        <translation>система координат теодолита стенда (повёрнута на десятки градусов); искомая матрица — в первой строке</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="756"/>
        <source>a rotation above 1 deg: shown in DMS</source>
        <translation>поворот больше 1°: показан в градусах, минутах, секундах</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="760"/>
        <source>rests on %1 readings nothing else checks: see Reliability</source>
        <translation>зависит от отсчётов, которые ничем не проверяются (%1): см. «Надёжность»</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="799"/>
        <source>Loop checks: no independent loop among the measured transitions (nothing to close).</source>
        <translation>Проверка контуров: среди измеренных переходов нет независимых контуров (замыкать нечего).</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="812"/>
        <source>Loop checks: </source>
        <translation>Проверка контуров: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="831"/>
        <source>Angles in DMS</source>
        <translation>Углы в ° &apos; &quot;</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="849"/>
        <source>rotation vector: </source>
        <translation>вектор поворота: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="851"/>
        <source>sigma in %1 axes: </source>
        <translation>СКО в осях %1: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="853"/>
        <source>direction / roll: </source>
        <translation>направление / разворот: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="854"/>
        <source>covariance (rad^2, %1 axes):</source>
        <translation>ковариация (рад^2, в осях %1):</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="855"/>
        <source>source: </source>
        <translation>источник: </translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="872"/>
        <source>consistent</source>
        <translation>согласованы</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="873"/>
        <source>NOT consistent</source>
        <translation>НЕ согласованы</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="878"/>
        <source>op 3 / op 4: M[mount &lt;- int] differs by %1&quot; between the two paths, chi2 %2 (%3 dof), p = %4: %5</source>
        <translation>оп. 3 / оп. 4: M[посад &lt;- ВСК] по двум путям различается на %1&quot;, хи-квадрат %2 (%3 ст. св.), p = %4: %5</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="892"/>
        <source>%1: M[body &lt;- int] by the cube and the mount path, chi2 %2 (%3 dof), p = %4: %5</source>
        <translation>%1: M[КА &lt;- ВСК] по пути через куб и через посадочные места, хи-квадрат %2 (%3 ст. св.), p = %4: %5</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="899"/>
        <source>%1: M[body &lt;- int] by the cube path only (no second path to test it against)</source>
        <translation>%1: M[КА &lt;- ВСК] только по пути через куб (второго пути для проверки нет)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="902"/>
        <source>%1: M[body &lt;- int] by the mount path only (no second path to test it against)</source>
        <translation>%1: M[КА &lt;- ВСК] только по пути через посадочные места (второго пути для проверки нет)</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="905"/>
        <source>warning: %1</source>
        <translation>предупреждение: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/results.py" line="906"/>
        <source>No consistency test in this combination.</source>
        <translation>В этом объединении нет проверки согласованности.</translation>
    </message>
</context>
<context>
    <name>ScanPlots</name>
    <message>
        <location filename="../../app/gui/plots.py" line="80"/>
        <source>Cross in the field of view (arrows: 1&quot; = %1)</source>
        <extracomment>residual arrows in the field-of-view plot: 1 arcsec is drawn as this many degrees margin around the cross in the field-of-view plot, deg pens of the two sigma curves; the planner&apos;s prediction and the paper&apos;s rule are drawn in the same colours, dashed and dotted a legend entry&apos;s line sample and spacing, px</extracomment>
        <translation>Крест в поле зрения (стрелки: 1&quot; = %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="83"/>
        <source>x, deg</source>
        <translation>x, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="84"/>
        <source>y, deg</source>
        <translation>y, град</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="89"/>
        <source>planned node</source>
        <translation>узел плана</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="91"/>
        <source>star measured</source>
        <translation>измеренная звезда</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="93"/>
        <source>residual</source>
        <translation>невязка</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="99"/>
        <source>sigma of M[cube &lt;- internal] vs points</source>
        <translation>СКО M[куб &lt;- ВСК] от числа точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="102"/>
        <location filename="../../app/gui/plots.py" line="124"/>
        <source>points taken</source>
        <translation>снято точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="103"/>
        <source>sigma, arcsec</source>
        <translation>СКО, угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="108"/>
        <source>direction</source>
        <translation>направление</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="111"/>
        <source>roll</source>
        <translation>разворот</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="114"/>
        <source>planner&apos;s prediction</source>
        <translation>прогноз планировщика</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="117"/>
        <source>paper&apos;s rule (Table 5)</source>
        <translation>правило статьи (табл. 5)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="123"/>
        <location filename="../../app/gui/plots.py" line="143"/>
        <source>chi-square</source>
        <translation>хи-квадрат</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="129"/>
        <source>chi2</source>
        <translation>хи2</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="131"/>
        <source>dof (expected)</source>
        <translation>ст. св. (ожидаемое)</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="142"/>
        <source>sigma</source>
        <translation>СКО</translation>
    </message>
    <message>
        <location filename="../../app/gui/plots.py" line="298"/>
        <source>%1 points: sigma %2&quot;/%3&quot;, chi2 %4 / dof %5</source>
        <translation>%1 точек: СКО %2&quot;/%3&quot;, хи-квадрат %4 / ст. св. %5</translation>
    </message>
</context>
<context>
    <name>SequencePanel</name>
    <message>
        <location filename="../../app/gui/sequence.py" line="32"/>
        <source>op 1: bracket seats to bracket cube</source>
        <extracomment>how each state of a sequence item is shown, and its colour</extracomment>
        <translation>оп. 1: посадочные места кронштейна к кубу кронштейна</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="33"/>
        <source>op 2a: instrument cube to internal frame</source>
        <translation>оп. 2а: куб прибора к ВСК</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="35"/>
        <source>op 2b: bracket cube, instrument cube, internal frame</source>
        <translation>оп. 2б: куб кронштейна, куб прибора, ВСК</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="37"/>
        <source>ops 3/4: M[mount &lt;- int] by two paths</source>
        <translation>оп. 3/4: M[посад &lt;- ВСК] по двум путям</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="43"/>
        <source>op 1</source>
        <translation>оп. 1</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="44"/>
        <source>op 2a</source>
        <translation>оп. 2а</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="45"/>
        <source>op 2b</source>
        <translation>оп. 2б</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="46"/>
        <source>ops 3/4</source>
        <translation>оп. 3/4</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="52"/>
        <source>Set up for op 1: leave the instrument out of the bracket; lay the plane-parallel mirror on the bracket&apos;s mounting plane and put the pattern ruler with its mirror on the bracket&apos;s class pins.</source>
        <translation>Подготовка к оп. 1: прибор в кронштейн не устанавливайте; положите плоскопараллельное зеркало на посадочную плоскость кронштейна и установите эталонную линейку с зеркалом на классные штифты кронштейна.</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="56"/>
        <source>Set up for op 2a: take the mirror and the ruler off the bracket; set the instrument on the stand facing the projection theodolite, its cube in view of the autocollimating theodolites.</source>
        <translation>Подготовка к оп. 2а: снимите зеркало и линейку с кронштейна; установите прибор на стенд напротив проецирующего теодолита так, чтобы его куб был виден автоколлимирующим теодолитам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="60"/>
        <source>Set up for op 2b: mount the instrument in the bracket (on its seats), both cubes in view of the autocollimating theodolites.</source>
        <translation>Подготовка к оп. 2б: установите прибор в кронштейн (на посадочные места) так, чтобы оба куба были видны автоколлимирующим теодолитам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="63"/>
        <source>Ops 3/4 take no readings: they combine the stored op 1, op 2a and op 2b sessions.</source>
        <translation>Оп. 3/4 не снимают отсчётов: они объединяют сохранённые сеансы оп. 1, 2а и 2б.</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="73"/>
        <source>interrupted (resume session %1)</source>
        <translation>прерван (продолжить сеанс %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="76"/>
        <source>NOT fine (session %1)</source>
        <translation>НЕ в порядке (сеанс %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="77"/>
        <source>complete (session %1)</source>
        <translation>завершён (сеанс %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="78"/>
        <source>not started</source>
        <translation>не начат</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="95"/>
        <source>operation</source>
        <translation>операция</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="95"/>
        <source>on this stand</source>
        <translation>на этом стенде</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="114"/>
        <source>Next</source>
        <translation>Далее</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="115"/>
        <source>Set-up done: start</source>
        <translation>Подготовлено: начать</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="116"/>
        <source>Refresh</source>
        <translation>Обновить</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="146"/>
        <source>Stage I complete</source>
        <translation>Этап I завершён</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="149"/>
        <source>Next: resume %1</source>
        <translation>Далее: продолжить %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="150"/>
        <location filename="../../app/gui/sequence.py" line="190"/>
        <source>Next: %1</source>
        <translation>Далее: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="167"/>
        <source>(The virtual stand changes its set-up itself.)</source>
        <translation>(Имитатор стенда меняет установку сам.)</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="181"/>
        <source>Stage I is complete on this stand.</source>
        <translation>Этап I на этом стенде завершён.</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="183"/>
        <source>%1 was interrupted: Next resumes session %2.</source>
        <translation>%1 прервана: «Далее» продолжит сеанс %2.</translation>
    </message>
    <message>
        <location filename="../../app/gui/sequence.py" line="187"/>
        <source>Next: ops 3/4 from the stored op 1, op 2a and op 2b sessions (they take no readings).</source>
        <translation>Далее: оп. 3/4 по сохранённым сеансам оп. 1, 2а и 2б (отсчётов они не снимают).</translation>
    </message>
</context>
<context>
    <name>SessionBrowser</name>
    <message>
        <location filename="../../app/gui/session_browser.py" line="121"/>
        <source>Stored sessions</source>
        <translation>Сохранённые сеансы</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="124"/>
        <location filename="../../app/gui/session_browser.py" line="166"/>
        <source>Session store</source>
        <translation>Хранилище сеансов</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="128"/>
        <source>Other store...</source>
        <translation>Другое хранилище...</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="131"/>
        <source>Read again</source>
        <translation>Прочитать заново</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="138"/>
        <source>id</source>
        <translation>№</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="138"/>
        <source>stand</source>
        <translation>стенд</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="138"/>
        <source>operation</source>
        <translation>операция</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="138"/>
        <source>operator</source>
        <translation>оператор</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="139"/>
        <source>started (UTC)</source>
        <translation>начат (UTC)</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="139"/>
        <source>status</source>
        <translation>состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="139"/>
        <location filename="../../app/gui/session_browser.py" line="240"/>
        <source>fine</source>
        <translation>в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="140"/>
        <source>observations</source>
        <translation>наблюдений</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="155"/>
        <source>Add to campaign</source>
        <translation>Добавить в кампанию</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="167"/>
        <source>Session stores (*.sqlite *.db);;All files (*)</source>
        <translation>Хранилища сеансов (*.sqlite *.db);;Все файлы (*)</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="175"/>
        <source>reading %1...</source>
        <translation>чтение %1...</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="207"/>
        <source>Stopped following the store: %1</source>
        <translation>Хранилище больше не отслеживается: %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="240"/>
        <source>not assessed</source>
        <translation>не оценён</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="241"/>
        <source>NOT fine</source>
        <translation>НЕ в порядке</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="231"/>
        <source>%1 sessions in %2; select several (Ctrl, Shift) and add them.</source>
        <translation>сеансов в %2: %1; выберите несколько (Ctrl, Shift) и добавьте их.</translation>
    </message>
    <message>
        <location filename="../../app/gui/session_browser.py" line="259"/>
        <source>Cannot read the store: %1</source>
        <translation>Не удаётся прочитать хранилище: %1</translation>
    </message>
</context>
<context>
    <name>SessionPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="498"/>
        <source>Store</source>
        <translation>Хранилище</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="498"/>
        <source>Stand</source>
        <translation>Стенд</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="499"/>
        <source>Session</source>
        <translation>Сеанс</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="500"/>
        <source>Operation</source>
        <translation>Операция</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="500"/>
        <source>Status</source>
        <translation>Состояние</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="501"/>
        <source>Observations</source>
        <translation>Наблюдения</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="502"/>
        <source>Started</source>
        <translation>Начат</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="512"/>
        <source>Resume session</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="513"/>
        <source>Refresh</source>
        <translation>Обновить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="517"/>
        <source>Interrupted:</source>
        <translation>Прерванные:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="535"/>
        <source>none</source>
        <translation>нет</translation>
    </message>
</context>
<context>
    <name>SettingsForm</name>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="158"/>
        <source>min %1</source>
        <extracomment>seconds a tested device has to answer height of the list of problems shown when a profile cannot be saved</extracomment>
        <translation>мин. %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="160"/>
        <source>max %1</source>
        <translation>макс. %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="162"/>
        <source>default %1</source>
        <translation>по умолчанию %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="181"/>
        <source>(this plugin has no settings)</source>
        <translation>(у этого модуля нет настроек)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="190"/>
        <source>(default: %1)</source>
        <translation>(по умолчанию: %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="202"/>
        <source>serial port or pyserial URL</source>
        <translation>последовательный порт или URL pyserial</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="248"/>
        <source>required</source>
        <translation>обязательно</translation>
    </message>
</context>
<context>
    <name>ShiftPlot</name>
    <message>
        <location filename="../../app/gui/campaign_view.py" line="649"/>
        <source>shift after - before (arcsec, source axes) with +-2 sigma; full scale +-%1&quot;</source>
        <extracomment>labels grow up to this factor when the graph is drawn small, to stay readable (row, axis, x of the dot - x of zero, scale)</extracomment>
        <translation>сдвиг «после» − «до» (угл. с, оси источника) с ±2σ; полная шкала ±%1&quot;</translation>
    </message>
</context>
<context>
    <name>StandChooser</name>
    <message>
        <location filename="../../app/gui/app.py" line="166"/>
        <source>Open stand profile</source>
        <extracomment>shipped translations (Qt Linguist .ts sources and compiled .qm) the settings key of the last stand profile opened</extracomment>
        <translation>Открыть профиль стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/app.py" line="167"/>
        <source>Stand profiles (*.json);;All files (*)</source>
        <translation>Профили стендов (*.json);;Все файлы (*)</translation>
    </message>
    <message>
        <location filename="../../app/gui/app.py" line="181"/>
        <source>New stand profile</source>
        <translation>Новый профиль стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/app.py" line="182"/>
        <source>Stand profiles (*.json)</source>
        <translation>Профили стендов (*.json)</translation>
    </message>
    <message>
        <location filename="../../app/gui/app.py" line="193"/>
        <source>Wrote %1. Fill in your devices and ports (the file says how), check it with `staralign stand check`, then open it.</source>
        <translation>Записан %1. Впишите свои приборы и порты (в файле сказано, как), проверьте его командой `staralign stand check`, затем откройте.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="657"/>
        <source>StarAlign - choose a stand</source>
        <translation>StarAlign - выбор стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="660"/>
        <source>Which stand?</source>
        <translation>Какой стенд?</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="666"/>
        <source>StarAlign works on the stand described by a stand profile (its theodolites, instruments, cubes and the plugins that drive them). Open yours, start one from the template, or try the virtual stand.</source>
        <translation>StarAlign работает на стенде, описанном профилем стенда (его теодолиты, приборы, кубы и модули, которые ими управляют). Откройте свой профиль, создайте новый по шаблону или попробуйте виртуальный стенд.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="672"/>
        <source>Open stand profile...</source>
        <translation>Открыть профиль стенда...</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="673"/>
        <source>New from template...</source>
        <translation>Новый по шаблону...</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="674"/>
        <source>Virtual stand (demo)</source>
        <translation>Виртуальный стенд (демо)</translation>
    </message>
</context>
<context>
    <name>StandDialog</name>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="718"/>
        <source>Stand set-up</source>
        <translation>Настройка стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="732"/>
        <source>names, separated by commas</source>
        <translation>имена через запятую</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="735"/>
        <source>Stand name:</source>
        <translation>Название стенда:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="736"/>
        <source>Site:</source>
        <translation>Место:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="737"/>
        <source>Operators:</source>
        <translation>Операторы:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="738"/>
        <source>Reference theodolite:</source>
        <translation>Опорный теодолит:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="739"/>
        <source>Projection theodolite:</source>
        <translation>Проецирующий теодолит:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="753"/>
        <source>Theodolites</source>
        <translation>Теодолиты</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="754"/>
        <source>Trackers</source>
        <translation>Звёздные датчики</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="755"/>
        <source>Cubes and frames</source>
        <translation>Кубы и системы координат</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="770"/>
        <source>(not saved yet)</source>
        <translation>(ещё не сохранён)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="772"/>
        <source>Save</source>
        <translation>Сохранить</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="773"/>
        <source>Save as...</source>
        <translation>Сохранить как...</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="774"/>
        <source>Close</source>
        <translation>Закрыть</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="851"/>
        <source>(none)</source>
        <translation>(нет)</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="919"/>
        <source>The profile is not saved: %1 problem(s):</source>
        <translation>Профиль не сохранён: проблем: %1:</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="926"/>
        <source>Save stand profile</source>
        <translation>Сохранить профиль стенда</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="927"/>
        <source>Stand profiles (*.json)</source>
        <translation>Профили стендов (*.json)</translation>
    </message>
</context>
<context>
    <name>StandView</name>
    <message>
        <location filename="../../app/gui/view3d.py" line="576"/>
        <source>Loading the 3D view...</source>
        <translation>Загрузка 3D-вида...</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="595"/>
        <source>Residual exaggeration</source>
        <translation>Увеличение невязок</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="602"/>
        <source>Arcsecond errors are invisible at true scale: the residuals (measured minus predicted star direction) are drawn this many times larger, the cube&apos;s misalignment to the internal frame %1 times less</source>
        <translation>Ошибки в угловые секунды в истинном масштабе не видны: невязки (измеренное минус предсказанное направление на звезду) показаны во столько раз крупнее, рассогласование куба с внутренней системой координат — в %1 раз меньше</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="834"/>
        <source>The stand (the camera follows the scan&apos;s readings)</source>
        <translation>Стенд (камера следует за отсчётами скана)</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="836"/>
        <source>Star point %1: the beam from %2 into the star tracker; the detector above it</source>
        <translation>Точка звезды %1: луч от %2 в звёздный датчик; над ним — детектор</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="840"/>
        <source>Autocollimation: %1 on the %2 face of %3</source>
        <translation>Автоколлимация: %1 на грань %2 куба %3</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="842"/>
        <source>Sighting: %1 on %2</source>
        <translation>Визирование: %1 на %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="849"/>
        <source>X axis</source>
        <translation>ось X</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="849"/>
        <source>Y axis</source>
        <translation>ось Y</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="850"/>
        <source>Z axis</source>
        <translation>ось Z</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="851"/>
        <source>measured star</source>
        <translation>измеренная звезда</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="852"/>
        <source>predicted star</source>
        <translation>предсказанная звезда</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="853"/>
        <source>residual x%1</source>
        <translation>невязка x%1</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="855"/>
        <source>scale bar: %1 arcsec of residual</source>
        <translation>масштабная линейка: невязка %1 угл. с</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="857"/>
        <source>star beam</source>
        <translation>луч звезды</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="858"/>
        <source>line of sight of the reading being taken</source>
        <translation>линия визирования снимаемого отсчёта</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="861"/>
        <source>its detector, enlarged, above it</source>
        <translation>его детектор, увеличенный, над ним</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="862"/>
        <source>instrument cube (misalignment x%1)</source>
        <translation>куб прибора (рассогласование x%1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="864"/>
        <source>bracket</source>
        <translation>кронштейн</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="865"/>
        <location filename="../../app/gui/view3d.py" line="938"/>
        <source>bracket cube</source>
        <translation>куб кронштейна</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="866"/>
        <source>theodolite</source>
        <translation>теодолит</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="867"/>
        <source>projection theodolite</source>
        <translation>проецирующий теодолит</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="868"/>
        <source>table</source>
        <translation>стол</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="876"/>
        <source>Triads X/Y/Z: the tracker&apos;s internal frame (long), its cube, the bracket cube. On the detector each star sits where it falls in the field of view; its arrow runs from the predicted to the measured position, exaggerated as the scale bar says.</source>
        <translation>Тройки осей X/Y/Z: внутренняя система координат датчика (длинные), его куб, куб кронштейна. На детекторе каждая звезда стоит там, где она попадает в поле зрения; её стрелка идёт от предсказанного положения к измеренному, с увеличением, указанным масштабной линейкой.</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="902"/>
        <source>projection</source>
        <translation>проецирующий</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="902"/>
        <source>reference</source>
        <translation>опорный</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="903"/>
        <source>autocollimation</source>
        <translation>автоколлимация</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="859"/>
        <location filename="../../app/gui/view3d.py" line="936"/>
        <source>star tracker</source>
        <translation>звёздный датчик</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="860"/>
        <source>its lens (toward the beam)</source>
        <translation>его объектив (к лучу)</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="937"/>
        <source>cube</source>
        <translation>куб</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="939"/>
        <source>detector (field of view)</source>
        <translation>детектор (поле зрения)</translation>
    </message>
    <message>
        <location filename="../../app/gui/view3d.py" line="632"/>
        <source>3D view unavailable: %1</source>
        <translation>3D-вид недоступен: %1</translation>
    </message>
</context>
<context>
    <name>WizardPanel</name>
    <message>
        <location filename="../../app/gui/panels.py" line="246"/>
        <source>Stage I, operation 2a: M[cube &lt;- internal]</source>
        <translation>Этап I, операция 2а: M[куб &lt;- ВСК]</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="248"/>
        <source>Operation:</source>
        <translation>Операция:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="252"/>
        <source>The operation the next session runs (every operation plugin of the registry)</source>
        <translation>Операция следующего сеанса (все модули операций из реестра)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="270"/>
        <source>Connect the devices, then start the scan.</source>
        <translation>Подключите приборы, затем начните скан.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="290"/>
        <source>Device:</source>
        <translation>Прибор:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="291"/>
        <source>Point at:</source>
        <translation>Наведение на:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="292"/>
        <source>Face / circle:</source>
        <translation>Грань / круг:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="293"/>
        <source>Repeats:</source>
        <translation>Повторы:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="294"/>
        <source>Set (DMS):</source>
        <translation>Установить (г°м′с″):</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="295"/>
        <source>Live reading:</source>
        <translation>Текущий отсчёт:</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="302"/>
        <source>Take reading (F5)</source>
        <translation>Снять отсчёт (F5)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="303"/>
        <source>Next (F6)</source>
        <translation>Далее (F6)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="311"/>
        <source> points</source>
        <translation> точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="312"/>
        <source>Start scan</source>
        <translation>Начать скан</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="313"/>
        <source>Pause</source>
        <translation>Пауза</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="314"/>
        <source>Resume</source>
        <translation>Продолжить</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="315"/>
        <source>Abort</source>
        <translation>Прервать</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="361"/>
        <source> (failed)</source>
        <translation> (сбой)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="363"/>
        <source> (combines stored sessions)</source>
        <translation> (объединяет сохранённые сеансы)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="388"/>
        <source>%1 takes no readings: it combines stored sessions of this stand. Check them below and press Combine.</source>
        <translation>%1 не снимает отсчётов: она объединяет сохранённые сеансы этого стенда. Отметьте их ниже и нажмите «Объединить».</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="403"/>
        <source>Step %1 of %2</source>
        <translation>Шаг %1 из %2</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="406"/>
        <source>Mutual sighting: point theodolite %1 at the telescope of %2 and read both circles.</source>
        <translation>Взаимное визирование: наведите теодолит %1 на трубу теодолита %2 и снимите отсчёты по обоим кругам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="409"/>
        <source>theodolite %1</source>
        <translation>теодолит %1</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="412"/>
        <source>Autocollimation: with theodolite %1, bring the reflected reticle of face %2 of %3 onto the crosshair and read both circles.</source>
        <translation>Автоколлимация: теодолитом %1 совместите отражённое изображение сетки от грани %2 куба %3 с перекрестием и снимите отсчёты по обоим кругам.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="419"/>
        <source>Scan %1: turn the projection theodolite %2 to the setting below; read its circles and the star tracker.</source>
        <translation>Скан, %1: поверните проецирующий теодолит %2 на установку ниже; снимите отсчёты по его кругам и звёздного датчика.</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="423"/>
        <source>star tracker %1, field of view (%2, %3)</source>
        <translation>звёздный датчик %1, поле зрения (%2, %3)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="485"/>
        <source> (circle %1)</source>
        <translation> (круг %1)</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="449"/>
        <source>%1 of %2 points done</source>
        <translation>снято %1 из %2 точек</translation>
    </message>
    <message>
        <location filename="../../app/gui/panels.py" line="452"/>
        <source>%1 of %2 points done, about %3 s left</source>
        <translation>снято %1 из %2 точек, осталось около %3 с</translation>
    </message>
</context>
<context>
    <name>_EntryTab</name>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="635"/>
        <source>Add</source>
        <translation>Добавить</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="636"/>
        <source>Remove</source>
        <translation>Удалить</translation>
    </message>
    <message>
        <location filename="../../app/gui/stand_dialog.py" line="656"/>
        <location filename="../../app/gui/stand_dialog.py" line="684"/>
        <source>(no id)</source>
        <translation>(без обозначения)</translation>
    </message>
</context>
</TS>

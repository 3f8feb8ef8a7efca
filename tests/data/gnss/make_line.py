#!/usr/bin/env python3
# Writes line.nmea: a 5 Hz receiver (GGA then RMC per epoch) driven north-east
# along a straight line from 52.0 N 5.0 E, 0.2 s per epoch from
# 2026-12-17T12:00:00Z: epochs 0-59 and 70-119 a 3-D fix at 10.0 m above mean
# sea level (geoid 46.9 m), epochs 60-69 no fix (the receiver lost the sky).
# Each epoch moves 1e-5 degrees of latitude and 2e-5 of longitude. Run:
#   python3 tests/data/gnss/make_line.py > tests/data/gnss/line.nmea
import sys


def checksum(body):
    c = 0
    for ch in body:
        c ^= ord(ch)
    return "%02X" % c


def degmin(v, digits_deg, pos, neg):
    a = abs(v)
    d = int(a)
    m = (a - d) * 60
    return "%0*d%07.4f" % (digits_deg, d, m), pos if v >= 0 else neg


out = []
for k in range(120):
    cs = 12 * 360000 + 20 * k  # hundredths of a second of the day
    tm = "%02d%02d%02d.%02d" % (cs // 360000, cs // 6000 % 60, cs // 100 % 60, cs % 100)
    if 60 <= k < 70:
        gga = "GPGGA,%s,,,,,0,00,99.99,,,,,," % tm
        rmc = "GPRMC,%s,V,,,,,,,171226,,,N" % tm
    else:
        la, ns = degmin(52.0 + k * 1e-5, 2, "N", "S")
        lo, ew = degmin(5.0 + k * 2e-5, 3, "E", "W")
        gga = "GPGGA,%s,%s,%s,%s,%s,1,08,0.9,10.0,M,46.9,M,," % (tm, la, ns, lo, ew)
        rmc = "GPRMC,%s,A,%s,%s,%s,%s,2.5,45.0,171226,,,A" % (tm, la, ns, lo, ew)
    out += ["$%s*%s" % (s, checksum(s)) for s in (gga, rmc)]
sys.stdout.write("".join(s + "\r\n" for s in out))

#!/usr/bin/env python3
# The error of the rotation the TRIAD frames (accelerometer anchor, single samples) measure over
# each freeze:10:1 window (the last row before it to the first row after it: 1 s from 5 s, every
# 10 s), against the truth's rotation over the same window: what a perfect telescoped bridge
# adds in one window. Windows with both ends moving and finite truth; rms over the windows, deg.
# Standard library only; BROAD (CC BY 4.0). Run from the repository root:
# python3 docs/triad_window_error.py
import gzip,csv,math,glob,os
def unit(v):
    n=math.sqrt(sum(x*x for x in v)); return [x/n for x in v]
def cross(a,b): return [a[1]*b[2]-a[2]*b[1],a[2]*b[0]-a[0]*b[2],a[0]*b[1]-a[1]*b[0]]
def triad(a,m):
    s1=unit(a); s2=unit(cross(s1,unit(m))); s3=cross(s1,s2)
    r1=[0,0,1]; r2=unit(cross(r1,[0,1,0])); r3=cross(r1,r2)
    # nav_from_body = M_ref M_obs^T, columns r and s
    return [[sum(R[i]*S[j] for R,S in zip((r1,r2,r3),(s1,s2,s3))) for j in range(3)] for i in range(3)]
def qmat(w,x,y,z):
    return [[1-2*(y*y+z*z),2*(x*y-w*z),2*(x*z+w*y)],[2*(x*y+w*z),1-2*(x*x+z*z),2*(y*z-w*x)],[2*(x*z-w*y),2*(y*z+w*x),1-2*(x*x+y*y)]]
def mul(A,B): return [[sum(A[i][k]*B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
def tr(A): return [[A[j][i] for j in range(3)] for i in range(3)]
def angles(E):
    w=math.sqrt(max(0,1+E[0][0]+E[1][1]+E[2][2]))/2
    x=(E[2][1]-E[1][2]); y=(E[0][2]-E[2][0]); z=(E[1][0]-E[0][1])
    if w>1e-6: x,y,z=x/(4*w),y/(4*w),z/(4*w)
    else:
        return 180,float('nan'),float('nan')
    tot=2*math.degrees(math.atan2(math.sqrt(x*x+y*y+z*z),w))
    hd=2*math.degrees(math.atan2(abs(z),w)); inc=2*math.degrees(math.acos(min(1,math.sqrt(w*w+z*z))))
    return tot,hd,inc
for path in sorted(glob.glob('../shared/data/broad/*.csv.gz')):
    rows=[r for r in csv.reader(gzip.open(path,'rt'))][1:]
    t0=float(rows[0][0]); res=[]
    k=5.0
    idx=0
    while True:
        # first rows at or after k and k+1
        while idx<len(rows) and float(rows[idx][0])-t0<k: idx+=1
        j=idx
        while j<len(rows) and float(rows[j][0])-t0<k+1: j+=1
        if j>=len(rows): break
        a,b=rows[idx-1],rows[j]   # last row before the window, first after
        ok=a[14]=='1' and b[14]=='1' and a[10]!='nan' and b[10]!='nan'
        if ok:
            Ta=triad([float(x) for x in a[4:7]],[float(x) for x in a[7:10]])
            Tb=triad([float(x) for x in b[4:7]],[float(x) for x in b[7:10]])
            Qa=qmat(*[float(x) for x in a[10:14]]); Qb=qmat(*[float(x) for x in b[10:14]])
            E=mul(mul(Tb,tr(Ta)),tr(mul(Qb,tr(Qa))))
            res.append(angles(E))
        k+=10
    n=len(res)
    rms=lambda i: math.sqrt(sum(r[i]**2 for r in res)/n) if n else float('nan')
    print(f"{os.path.basename(path)[:44]:44s} windows {n:2d}  1-s TRIAD rotation error rms: total {rms(0):6.1f} heading {rms(1):6.1f} incl {rms(2):5.1f} deg  max total {max(r[0] for r in res) if n else 0:6.1f}")


// Static parts of the HTML report page; see report_assets.h.
#include "report/report_assets.h"

namespace lcol {

const char* const kReportCss = R"CSS(
:root{--bg:#f5f6fa;--ink:#1c2333;--mute:#5f6b80;--line:#e2e6ee;--card:#fff;--accent:#2f5bea;
--red:#e5322d;--green:#1d9a5b;--view:#eef1f6}
*{box-sizing:border-box}
html{scroll-behavior:smooth}
body{margin:0;background:var(--bg);color:var(--ink);font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif}
.wrap{max-width:1180px;margin:0 auto;padding:0 24px}
header{background:linear-gradient(135deg,#17203a,#263a6e);color:#fff;padding:26px 0 0}
header .brand{font-size:12px;letter-spacing:.14em;text-transform:uppercase;opacity:.7}
header h1{margin:4px 0 6px;font-size:30px;font-weight:650}
header .meta{margin:0 0 14px;opacity:.85;font-size:14px}
nav{display:flex;gap:4px;flex-wrap:wrap}
nav a{color:#dfe6ff;text-decoration:none;padding:8px 12px;border-radius:8px 8px 0 0;font-size:14px}
nav a:hover{background:rgba(255,255,255,.12)}
main{padding-bottom:30px}
section{background:var(--card);border:1px solid var(--line);border-radius:14px;padding:20px 24px;margin:22px 0;box-shadow:0 1px 2px rgba(20,30,60,.04)}
section h2{margin:0 0 4px;font-size:20px;font-weight:650}
section h3{margin:18px 0 8px;font-size:16px;font-weight:600}
.lead{margin:0 0 14px;color:var(--mute);max-width:880px}
.small{font-size:13px;color:var(--mute)}
.missing{color:#9a6a00;background:#fff7e0;border:1px solid #f3e0a8;border-radius:8px;padding:8px 12px;display:inline-block}
.red{color:var(--red);font-weight:600}
.cards{display:grid;grid-template-columns:repeat(auto-fit,minmax(165px,1fr));gap:14px;background:none;border:0;box-shadow:none;padding:0}
.card{background:var(--card);border:1px solid var(--line);border-radius:14px;padding:16px 18px}
.card .value{font-size:26px;font-weight:680;letter-spacing:-.01em;font-variant-numeric:tabular-nums}
.card .label{color:var(--ink);font-size:14px}
.card .note{color:var(--mute);font-size:12px;margin-top:2px}
.viewer-tools{display:flex;justify-content:space-between;align-items:center;gap:12px;flex-wrap:wrap;margin-bottom:10px}
.pills{display:flex;gap:6px;flex-wrap:wrap}
button{font:inherit;font-size:13px;border:1px solid var(--line);background:#fff;border-radius:999px;padding:5px 12px;cursor:pointer;color:var(--ink)}
button:hover{border-color:#b9c3d8}
button.on{background:var(--accent);border-color:var(--accent);color:#fff}
button small{opacity:.75}
.toggles{display:flex;gap:12px;align-items:center;font-size:13px;color:var(--mute)}
.view{position:relative;height:520px;background:var(--view);border-radius:12px;overflow:hidden;border:1px solid var(--line)}
#domain-view{height:560px}#region-view{height:480px}
.view canvas{display:block;width:100%;height:100%}
.tag{position:absolute;top:12px;background:rgba(255,255,255,.9);border:1px solid var(--line);border-radius:8px;padding:4px 10px;font-size:13px;pointer-events:none}
.tag.l{left:12px}.tag.r{right:12px}
.hint{position:absolute;bottom:10px;left:0;right:0;text-align:center;font-size:12px;color:var(--mute);pointer-events:none}
.noviewer{padding:40px;text-align:center;color:#8a4b00;background:#fff4e0;border-radius:12px;border:1px solid #f0d9a8}
.ok{color:var(--green);font-weight:600}.no{color:var(--red);font-weight:600}
table.data{border-collapse:collapse;width:100%;font-size:14px;font-variant-numeric:tabular-nums}
table.data.narrow{max-width:640px}
table.data th,table.data td{padding:7px 10px;border-bottom:1px solid var(--line);text-align:left;vertical-align:top}
table.data thead th{font-size:12px;text-transform:uppercase;letter-spacing:.05em;color:var(--mute);font-weight:600;border-bottom:2px solid var(--line)}
table.data tbody th{font-weight:500}
table.data td.num{text-align:right;white-space:nowrap}
table.data td.paper{color:var(--mute);font-style:italic}
table.data td.ours{font-weight:600}
table.data tr.hl{background:#f1f5ff}
table.poses tr.viewable{cursor:pointer}
table.poses tr.viewable:hover{background:#f1f5ff}
table.poses tr.sel{background:#e6edff}
.eye{color:var(--accent);font-size:11px}
.scroll{max-height:420px;overflow:auto;border:1px solid var(--line);border-radius:10px}
.scroll table.data thead th{position:sticky;top:0;background:#fff}
.split{display:grid;grid-template-columns:minmax(0,1.35fr) minmax(0,1fr);gap:28px;align-items:start}
@media(max-width:860px){.split{grid-template-columns:1fr}}
table.confusion{border-collapse:separate;border-spacing:6px;font-variant-numeric:tabular-nums}
table.confusion th{font-size:12px;color:var(--mute);font-weight:600;text-transform:uppercase;letter-spacing:.04em}
table.confusion th.rowh{text-align:right;padding-right:6px}
td.cm{width:150px;height:92px;border-radius:10px;text-align:center;vertical-align:middle}
td.cm.good{background:rgba(29,154,91,var(--a))}
td.cm.bad{background:rgba(229,50,45,var(--a))}
.cmv{font-size:22px;font-weight:680}.cml{font-size:12px;color:#26324a}
.figs{display:grid;grid-template-columns:1fr 1fr;gap:20px;margin-top:18px}
@media(max-width:860px){.figs{grid-template-columns:1fr}}
figure{margin:0;background:#fff;border:1px solid var(--line);border-radius:10px;padding:10px}
figure svg,figure img.fig{width:100%;height:auto;display:block}
figcaption{font-size:13px;color:var(--mute);margin-top:6px}
.legend{display:flex;flex-wrap:wrap;gap:6px 14px;font-size:13px}
.lg{display:inline-flex;align-items:center;gap:6px}.lg i{width:14px;height:14px;border-radius:4px;display:inline-block;border:1px solid rgba(0,0,0,.15)}
.lg small{color:var(--mute)}
.bars{display:grid;gap:6px;max-width:820px}
.bar{display:grid;grid-template-columns:180px 1fr 90px;gap:10px;align-items:center;font-size:14px}
.bt{background:#eef1f6;border-radius:6px;height:14px;overflow:hidden}
.bf{display:block;height:100%;background:linear-gradient(90deg,#2f5bea,#6f8ff5);border-radius:6px}
.bv{text-align:right;font-variant-numeric:tabular-nums}
.bar.total{font-weight:600;border-top:1px solid var(--line);padding-top:6px}.bar.total .bt{background:none}
ul.files{columns:2;font-size:13px;padding-left:18px;margin:0}
ul.files.missing{color:#9a6a00}
code{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;font-size:.92em}
#errors{position:sticky;top:0;z-index:9;background:var(--red);color:#fff;padding:10px 24px;font-weight:600}
footer{color:var(--mute);font-size:12px;padding:10px 24px 40px}
)CSS";

const char* const kReportErrorHook = R"JS(
(function(){
  var root=document.documentElement;
  window.__lcolErrors=[];
  window.__lcolFail=function(msg){
    window.__lcolErrors.push(String(msg));
    root.setAttribute('data-lcol-errors',window.__lcolErrors.join(' | '));
    root.setAttribute('data-lcol-status','error');
    var d=document.getElementById('errors');
    if(d){d.hidden=false;d.textContent='Script error: '+window.__lcolErrors.join('; ');}
  };
  window.addEventListener('error',function(e){
    if(e.target&&e.target!==window&&e.target.src){window.__lcolFail('could not load '+e.target.src);return;}
    window.__lcolFail((e.message||'error')+' ('+(e.filename||'')+':'+(e.lineno||0)+')');
  },true);
  window.addEventListener('unhandledrejection',function(e){window.__lcolFail('unhandled rejection: '+(e.reason&&e.reason.message||e.reason));});
})();
)JS";

const char* const kReportJs = R"JS(
(function(){
'use strict';
var root=document.documentElement, D=window.LCOL_DATA;
function fail(m){window.__lcolFail(m);}
if(!D){fail('data.js did not load');return;}
if(window.LCOL_DATA_ID!==root.getAttribute('data-lcol-data')){fail('data.js belongs to another build of this page (a report run stopped between its two files?); run lcollision report again');return;}
function bytes(s){var b=atob(s),u=new Uint8Array(b.length);for(var i=0;i<b.length;i++)u[i]=b.charCodeAt(i);return u;}
function f32(s){var u=bytes(s);return new Float32Array(u.buffer,0,u.length>>2);}
function u32(s){var u=bytes(s);return new Uint32Array(u.buffer,0,u.length>>2);}
function fmt(x){if(x===undefined||x===null||!isFinite(x))return '\u2014';if(x===0)return '0';var a=Math.abs(x);return (a<1e-3||a>=1e6)?x.toExponential(2):(+x.toPrecision(3)).toString();}

var poseById={};D.poses.forEach(function(p){poseById[p.id]=p;});
var current=D.poses.length?D.poses[0].id:null;

// Pose table rows and buttons select the pose in the viewer.
function markSelected(){
  document.querySelectorAll('#pose-buttons button').forEach(function(b){b.classList.toggle('on',b.getAttribute('data-pose')===current);});
  document.querySelectorAll('table.poses tr.viewable').forEach(function(r){r.classList.toggle('sel',r.getAttribute('data-pose')===current);});
  var p=poseById[current],c=document.getElementById('pose-caption');
  if(p&&c){
    var s='Pose '+p.id+': '+(p.after.pairs===0?'collision-free after the response':p.after.pairs+' colliding pairs remain')+
      (p.certified_known?(p.certified?' (certified by the exact detector)':' (not certified)'):'')+
      '. Colliding pairs '+p.before.pairs+' \u2192 '+p.after.pairs+'; exact energy '+fmt(p.before.energy)+' \u2192 '+fmt(p.after.energy);
    if(p.iterations!==undefined)s+='; '+p.iterations+' iterations';
    if(p.ms!==undefined)s+=', '+fmt(p.ms)+' ms';
    if(p.drift_mm!==undefined)s+='; mean vertex drift '+fmt(p.drift_mm)+' mm';
    c.textContent=s+'.';
  }
}
markSelected();

if(!D.viewer){root.setAttribute('data-lcol-status','no-viewer');return;}
if(typeof THREE==='undefined'){fail('three.min.js did not load');return;}
if(typeof THREE.OrbitControls==='undefined'){fail('OrbitControls.js did not load');return;}

var BG=0xeef1f6, BODY=0xc3cee0, HIT=0xe5322d;
var topo=D.topologies.map(function(t){return {index:u32(t.faces)};});
var views=[], pending=0;
var xray=false, wire=false;

// Orientation: the up axis is the longest extent of the reference mesh (the domain mesh,
// else the first start pose), pointing to its narrower end (the head, not the feet); the
// shortest extent (body depth) faces the camera. The "up" button cycles auto, +x ... -z.
function extents(pos){
  var lo=[Infinity,Infinity,Infinity],hi=[-Infinity,-Infinity,-Infinity];
  for(var i=0;i<pos.length;i+=3)for(var k=0;k<3;k++){var v=pos[i+k];if(v<lo[k])lo[k]=v;if(v>hi[k])hi[k]=v;}
  return {lo:lo,hi:hi,e:[hi[0]-lo[0],hi[1]-lo[1],hi[2]-lo[2]]};
}
var refPos=D.domains?f32(D.domains.v):(D.poses.length?f32(D.poses[0].before.v):new Float32Array(9));
var refExt=extents(refPos);
function autoUp(){
  var e=refExt.e,a=e[0]>=e[1]&&e[0]>=e[2]?0:(e[1]>=e[2]?1:2),b=(a+1)%3,c=(a+2)%3,t=0.12*e[a];
  var w=[[Infinity,-Infinity,Infinity,-Infinity],[Infinity,-Infinity,Infinity,-Infinity]];
  for(var i=0;i<refPos.length;i+=3){
    var v=refPos[i+a],s=v>refExt.hi[a]-t?0:(v<refExt.lo[a]+t?1:-1);if(s<0)continue;
    var q=w[s];q[0]=Math.min(q[0],refPos[i+b]);q[1]=Math.max(q[1],refPos[i+b]);q[2]=Math.min(q[2],refPos[i+c]);q[3]=Math.max(q[3],refPos[i+c]);
  }
  var top=Math.max(w[0][1]-w[0][0],w[0][3]-w[0][2]),bot=Math.max(w[1][1]-w[1][0],w[1][3]-w[1][2]);
  return {axis:a,sign:top<=bot?1:-1};
}
var AUTO=autoUp(),upSetting='auto';
var UPS=['auto','+x','-x','+y','-y','+z','-z'];
function upAxis(){if(upSetting==='auto')return AUTO;return {axis:'xyz'.indexOf(upSetting[1]),sign:upSetting[0]==='+'?1:-1};}
function applyUp(obj){
  var u=upAxis(),e=refExt.e,o=[0,1,2].filter(function(k){return k!==u.axis;}),d=e[o[0]]<=e[o[1]]?o[0]:o[1];
  var up=new THREE.Vector3(),depth=new THREE.Vector3();up.setComponent(u.axis,u.sign);depth.setComponent(d,1);
  var side=new THREE.Vector3().crossVectors(up,depth);
  var m=new THREE.Matrix4().makeBasis(side,up,depth).transpose();
  obj.setRotationFromMatrix(m);
}

var bodyMat=new THREE.MeshStandardMaterial({color:BODY,roughness:0.72,metalness:0.0,side:THREE.DoubleSide});
var hitMat=new THREE.MeshStandardMaterial({color:HIT,emissive:0x6a0c08,roughness:0.6,side:THREE.DoubleSide,
  polygonOffset:true,polygonOffsetFactor:-2,polygonOffsetUnits:-2});
// Colliding triangles hidden inside the body still show, faintly, through it.
var ghostMat=new THREE.MeshBasicMaterial({color:HIT,transparent:true,opacity:0.35,depthTest:false,depthWrite:false,side:THREE.DoubleSide});
var domMat=new THREE.MeshStandardMaterial({vertexColors:true,roughness:0.8,metalness:0.0,side:THREE.DoubleSide});
function updateMaterials(){
  bodyMat.transparent=xray;bodyMat.opacity=xray?0.22:1;bodyMat.depthWrite=!xray;bodyMat.wireframe=wire;
  hitMat.depthTest=!xray;ghostMat.visible=!xray;domMat.wireframe=wire;
  [bodyMat,hitMat,ghostMat,domMat].forEach(function(m){m.needsUpdate=true;});
}

function baseGeometry(t,vb64){
  var g=new THREE.BufferGeometry();
  g.setAttribute('position',new THREE.BufferAttribute(f32(vb64),3));
  g.setIndex(new THREE.BufferAttribute(topo[t].index,1));
  g.computeVertexNormals();
  return g;
}
function hitGeometry(base,t,hb64){
  var hits=u32(hb64),src=topo[t].index,idx=new Uint32Array(hits.length*3);
  for(var i=0;i<hits.length;i++){idx[3*i]=src[3*hits[i]];idx[3*i+1]=src[3*hits[i]+1];idx[3*i+2]=src[3*hits[i]+2];}
  var g=new THREE.BufferGeometry();
  g.setAttribute('position',base.getAttribute('position'));
  g.setAttribute('normal',base.getAttribute('normal'));
  g.setIndex(new THREE.BufferAttribute(idx,1));
  return g;
}
function disposeTree(o){o.traverse(function(c){if(c.geometry)c.geometry.dispose();});}  // shared geometries: dispose() twice is harmless

function View(el,name){
  var self=this;this.el=el;this.name=name;this.first=true;
  var r;
  try{r=new THREE.WebGLRenderer({antialias:true,preserveDrawingBuffer:true});}
  catch(e){el.insertAdjacentHTML('beforeend','<div class="noviewer">WebGL is not available in this browser: '+e.message+'</div>');fail('WebGL: '+e.message);throw e;}
  r.setPixelRatio(Math.min(window.devicePixelRatio||1,2));
  r.setClearColor(BG,1);
  el.insertBefore(r.domElement,el.firstChild);
  this.renderer=r;
  this.scene=new THREE.Scene();
  this.camera=new THREE.PerspectiveCamera(30,1,0.001,1000);
  this.scene.add(new THREE.HemisphereLight(0xffffff,0x6d7489,0.55));
  var key=new THREE.DirectionalLight(0xffffff,0.6);key.position.set(0.5,1,1.2);this.camera.add(key);
  var fill=new THREE.DirectionalLight(0xffffff,0.2);fill.position.set(-1,-0.3,-0.5);this.camera.add(fill);
  this.scene.add(this.camera);
  this.content=new THREE.Group();this.scene.add(this.content);
  this.controls=new THREE.OrbitControls(this.camera,r.domElement);
  this.controls.addEventListener('change',function(){self.request();});
  this.queued=false;
  pending++;
  window.addEventListener('resize',function(){self.resize();self.request();});
}
View.prototype.resize=function(){
  var w=Math.max(1,this.el.clientWidth),h=Math.max(1,this.el.clientHeight);
  this.renderer.setSize(w,h,true);this.camera.aspect=w/h;this.camera.updateProjectionMatrix();
};
View.prototype.frame=function(){
  this.content.updateMatrixWorld(true);
  var box=new THREE.Box3().setFromObject(this.content),c=new THREE.Vector3(),s=new THREE.Vector3();
  box.getCenter(c);box.getSize(s);
  var fov=this.camera.fov*Math.PI/180,aspect=this.camera.aspect;
  var dv=(s.y/2)/Math.tan(fov/2),dh=(s.x/2)/(Math.tan(fov/2)*aspect),d=Math.max(dv,dh)*1.12+s.z/2;
  var dir=new THREE.Vector3(0.18,0.12,1).normalize();
  this.camera.position.copy(c).addScaledVector(dir,d);
  this.camera.near=d/100;this.camera.far=d*100;this.camera.updateProjectionMatrix();
  this.controls.target.copy(c);this.controls.update();
};
View.prototype.request=function(){
  var self=this;if(this.queued)return;this.queued=true;
  requestAnimationFrame(function(){self.queued=false;self.draw();});
};
View.prototype.draw=function(){
  this.renderer.render(this.scene,this.camera);
  if(this.first){
    this.first=false;
    var gl=this.renderer.getContext(),w=gl.drawingBufferWidth,h=gl.drawingBufferHeight,px=new Uint8Array(w*h*4),n=0;
    gl.readPixels(0,0,w,h,gl.RGBA,gl.UNSIGNED_BYTE,px);
    var br=px[0],bgc=px[1],bb=px[2];  // a corner pixel is background
    for(var y=0;y<h;y+=4)for(var x=0;x<w;x+=4){var i=4*(y*w+x);if(Math.abs(px[i]-br)+Math.abs(px[i+1]-bgc)+Math.abs(px[i+2]-bb)>24)n++;}
    root.setAttribute('data-lcol-pixels-'+this.name,String(n));
    if(n===0)fail('the '+this.name+' view rendered nothing');
    pending--;
    if(pending===0&&!window.__lcolErrors.length){root.setAttribute('data-lcol-status','ok');document.title+=' [rendered]';}
  }
};

// ---- before / after ----
var poseView=null;
function wrapMesh(meshes,center){
  var inner=new THREE.Group();meshes.forEach(function(m){inner.add(m);});inner.position.copy(center).multiplyScalar(-1);
  var rot=new THREE.Group();rot.add(inner);applyUp(rot);
  var outer=new THREE.Group();outer.add(rot);return outer;
}
function showPose(id){
  if(!poseView)return;var p=poseById[id];if(!p)return;current=id;
  disposeTree(poseView.content);poseView.content.clear();
  var sides=[['before',p.before],['after',p.after]],groups=[],center=null;
  sides.forEach(function(sd){
    var g=baseGeometry(p.topology,sd[1].v);
    if(!center){g.computeBoundingBox();center=new THREE.Vector3();g.boundingBox.getCenter(center);}
    var ms=[new THREE.Mesh(g,bodyMat)];
    if(sd[1].nhits>0){
      var hg=hitGeometry(g,p.topology,sd[1].hits),ghost=new THREE.Mesh(hg,ghostMat);
      ghost.renderOrder=2;ms.push(new THREE.Mesh(hg,hitMat));ms.push(ghost);
    }
    groups.push(wrapMesh(ms,center));
  });
  groups[0].updateMatrixWorld(true);
  var b=new THREE.Box3().setFromObject(groups[0]),s=new THREE.Vector3();b.getSize(s);
  var off=s.x*0.62+0.04*s.y;
  groups[0].position.x=-off;groups[1].position.x=off;
  groups.forEach(function(g){poseView.content.add(g);});
  document.getElementById('tag-before').innerHTML='<b>before</b> \u00b7 <span class="red">'+p.before.pairs+' colliding pairs</span> ('+p.before.nhits+' triangles)';
  document.getElementById('tag-after').innerHTML='<b>after</b> \u00b7 '+(p.after.pairs===0?'<span class="ok">collision-free'+(p.certified?' (certified)':'')+'</span>':'<span class="red">'+p.after.pairs+' pairs remain</span>');
  poseView.frame();markSelected();poseView.request();
}

// ---- domains and contact regions: a coloured reference, front and back ----
var domView=null,regView=null;
function showColoured(view,d){
  if(!view||!d)return;
  disposeTree(view.content);view.content.clear();
  var g=baseGeometry(d.topology,d.v);
  if(d.coloured)g.setAttribute('color',new THREE.BufferAttribute(bytes(d.c),3,true));
  g.computeBoundingBox();var c=new THREE.Vector3();g.boundingBox.getCenter(c);
  var front=wrapMesh([new THREE.Mesh(g,d.coloured?domMat:bodyMat)],c);
  var back=wrapMesh([new THREE.Mesh(g,d.coloured?domMat:bodyMat)],c);
  back.children[0].rotateOnWorldAxis(new THREE.Vector3(0,1,0),Math.PI);
  front.updateMatrixWorld(true);var b=new THREE.Box3().setFromObject(front),s=new THREE.Vector3();b.getSize(s);
  var off=s.x*0.6+0.04*s.y;front.position.x=-off;back.position.x=off;
  view.content.add(front);view.content.add(back);
  view.frame();view.request();
}

try{
  var pe=document.getElementById('pose-view');
  if(pe&&D.poses.length){poseView=new View(pe,'poses');views.push(poseView);}
  var de=document.getElementById('domain-view');
  if(de&&D.domains){domView=new View(de,'domains');views.push(domView);}
  var rge=document.getElementById('region-view');
  if(rge&&D.regions){regView=new View(rge,'regions');views.push(regView);}
  views.forEach(function(v){v.resize();});
  updateMaterials();
  if(poseView)showPose(current);
  showColoured(domView,D.domains);
  showColoured(regView,D.regions);
  views.forEach(function(v){v.draw();});  // the first frame at once (also in headless browsers)
  if(!views.length)root.setAttribute('data-lcol-status','ok');
}catch(e){fail(e&&e.message?e.message:String(e));}

document.querySelectorAll('#pose-buttons button').forEach(function(b){b.addEventListener('click',function(){showPose(b.getAttribute('data-pose'));});});
document.querySelectorAll('table.poses tr.viewable').forEach(function(r){r.addEventListener('click',function(){
  showPose(r.getAttribute('data-pose'));document.getElementById('viewer').scrollIntoView();});});
var xr=document.getElementById('xray');if(xr)xr.addEventListener('change',function(){xray=xr.checked;updateMaterials();views.forEach(function(v){v.request();});});
var wr=document.getElementById('wire');if(wr)wr.addEventListener('change',function(){wire=wr.checked;updateMaterials();views.forEach(function(v){v.request();});});
var ub=document.getElementById('upaxis');
if(ub)ub.addEventListener('click',function(){
  upSetting=UPS[(UPS.indexOf(upSetting)+1)%UPS.length];
  ub.textContent='up: '+upSetting;
  if(poseView)showPose(current);showColoured(domView,D.domains);showColoured(regView,D.regions);
});
var rc=document.getElementById('resetcam');
if(rc)rc.addEventListener('click',function(){views.forEach(function(v){v.frame();v.request();});});
})();
)JS";

}  // namespace lcol
